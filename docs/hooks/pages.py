"""MkDocs hook: the pages written from the code at build time, so that they cannot drift.

* ``scenario-format.md``: every key of a scenario file, its type and default (from the
  dataclasses the file is read into and the key lists of :mod:`evade.scenarios.schema`) and
  its bounds, found by asking :func:`evade.validate_scenario` about probe values: a value is
  out of bounds when the validator refuses it naming that very key.
* ``policies.md``: every registered evader and pursuer team, from the registry
  (:func:`evade.policies.policy_names`, :func:`~evade.policies.policy_options`) and the
  classes' numpydoc docstrings.

``mkdocs.yml`` names this file under ``hooks:``; ``pages()`` gives the pages as text, and
``python docs/hooks/pages.py`` writes them under docs/, where the repository keeps a copy for
readers of the sources (the tests check that copy against ``pages()``).
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from pathlib import Path

from evade import EvadeError, Ring, Scenario, Shell, load_scenario, validate_scenario
from evade.core import validate as core_validate
from evade.fields import FieldConfig
from evade.policies import policy_class, policy_names, policy_options
from evade.policies.registry import preset_of
from evade.scenarios import schema
from evade.scenarios.sweep import SWEEPABLE
from evade.sim import EvaderConfig, PursuersConfig, SimConfig, Starts

GENERATED_NOTE = (
    "<!-- Written at build time by docs/hooks/pages.py from the code: edit the code, "
    "not this page. -->"
)

# -- the scenario format ------------------------------------------------------------------

# section -> (the keys the parser accepts, the dataclass the section is read into)
SECTIONS = {
    "field": (schema.FIELD_KEYS, FieldConfig),
    "evader": (schema.EVADER_KEYS, EvaderConfig),
    "pursuers": (schema.PURSUER_KEYS, PursuersConfig),
    "pursuers.ring": (schema.RING_KEYS, Ring),
    "pursuers.shell": (schema.SHELL_KEYS, Shell),
    "sim": (schema.SIM_KEYS, SimConfig),
    "starts": (schema.STARTS_KEYS, Starts),
}

# the probes: integers are tried from -1 up, reals at these values
INT_PROBES = (-1, 0, 1, 2, 3, 4, 5, 6, 7, 8)
REAL_PROBES = (-1.0, 0.0)


def _base(path: str) -> Scenario:
    """A valid scenario that has the part ``path`` belongs to."""
    if path.startswith("pursuers.shell"):
        return load_scenario("cage-3d")
    if path.startswith("pursuers.ring"):
        return load_scenario("ring-of-eight").with_(field=dict(cells=64))
    s = load_scenario("open-square").with_(field=dict(cells=64))
    if path.startswith("starts."):
        s = s.with_(starts=dict(mode="uniform", min_separation=2.0))
    return s


def _set(s: Scenario, path: str, value) -> Scenario:
    """``s`` with the value at the dotted ``path`` replaced."""
    section, _, key = path.rpartition(".")
    if section in ("pursuers.ring", "pursuers.shell"):
        part = section.split(".")[1]
        inner = dataclasses.replace(getattr(s.pursuers, part), **{key: value})
        return s.with_(pursuers={part: inner})
    return s.with_(**{section: {key: value}})


def _verdict(path: str, value) -> str | None:
    """The validator's message when it refuses ``value`` at ``path`` naming that key, else
    None (accepted, or refused for another key's sake)."""
    try:
        validate_scenario(_set(_base(path), path, value))
    except EvadeError as exc:
        message = str(exc)
        if message.startswith(path + ":") or message.startswith(path + "["):
            return message
    return None


def _type_name(annotation) -> str:
    text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", "")
    return text.replace("typing.", "")


def _shown_type(annotation: str) -> str:
    """A type for the table: ``float | None`` read as "float or none"."""
    return " or ".join(
        f"`{t.strip()}`" if t.strip() != "None" else "none" for t in annotation.split("|")
    )


def _is_int(annotation: str) -> bool:
    return re.fullmatch(r"int( \| None)?", annotation) is not None


def _is_real(annotation: str) -> bool:
    return re.fullmatch(r"float( \| None)?", annotation) is not None


def _default(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return "required"
    if value is None:
        return "none"
    if isinstance(value, dict) and not value:
        return "{}"
    return f"`{value!r}`" if not isinstance(value, tuple) else f"`{list(value)!r}`"


def _bound(path: str, annotation: str) -> tuple[str, str]:
    """(the bound as a phrase, an example of the validator's message) for a number key."""
    if _is_int(annotation):
        refused = {v: _verdict(path, v) for v in INT_PROBES}
        accepted = [v for v, m in refused.items() if m is None]
        if not accepted:
            return "", ""
        least = accepted[0]
        if all(refused[v] is not None for v in INT_PROBES if v < least) and least > -1:
            example = refused[least - 1]
            return f"integer ≥ {least}", example or ""
        return "integer", ""
    if _is_real(annotation):
        negative, zero = (_verdict(path, v) for v in REAL_PROBES)
        if negative and zero:
            return "> 0", zero
        if negative:
            return "≥ 0", negative
        return "any real", ""
    return "", ""


def _escape(text: str) -> str:
    """``text`` safe in a table cell, read the same by MkDocs and by GitHub: a pipe outside a
    code span escaped, and inside one (where the two read an escape differently) a norm's
    ``\\|`` as ‖ and a lone pipe as ∣."""
    parts = text.split("`")
    for k, part in enumerate(parts):
        if k % 2:
            parts[k] = part.replace("\\|", "‖").replace("|", "∣")
        else:
            parts[k] = part.replace("|", "\\|")
    return "`".join(parts)


def _section_table(section: str) -> list[str]:
    keys, cls = SECTIONS[section]
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = {name: str(f.type) for name, f in fields.items()}
    rows = [
        "| key | type | default | bound (from the validator) "
        "| the validator's message at the bound |",
        "|---|---|---|---|---|",
    ]
    for key in keys:
        if key not in fields:  # the parser accepts a key the dataclass does not have
            raise RuntimeError(f"scenario key {section}.{key} has no field in {cls.__name__}")
        annotation = _type_name(hints[key])
        bound, example = _bound(f"{section}.{key}", annotation)
        shown = f"`{_escape(example)}`" if example else ""
        rows.append(
            f"| `{key}` | {_shown_type(annotation)} | {_escape(_default(fields[key]))} | "
            f"{bound} | {shown} |"
        )
    return rows


def _constants(module) -> list[tuple[str, str, str]]:
    """(name, value, the ``#:`` comment above it) of the module's documented constants."""
    out, comment = [], []
    for line in inspect.getsource(module).splitlines():
        if line.startswith("#:"):
            comment.append(line[2:].strip())
            continue
        match = re.match(r"([A-Z_][A-Z0-9_]*)\s*(?::[^=]*)?=", line)
        if match and comment:
            value = getattr(module, match.group(1))
            if isinstance(value, int | float) and not isinstance(value, bool):
                out.append((match.group(1), f"{value:g}", " ".join(comment)))
        comment = []
    return out


def scenario_page() -> str:
    lines = [
        GENERATED_NOTE,
        "# The scenario format",
        "",
        "A scenario is a TOML file (or the `Scenario` built from it in Python). The tables "
        "below are written when the documentation is built: the keys are the ones the parser "
        "accepts (`evade.scenarios.schema`), the types and defaults those of the dataclasses "
        "a section is read into, and the bounds are found by handing "
        "`evade.validate_scenario` probe values (integers from −1 up, reals −1 and 0): a "
        "value is out of bounds when the validator refuses it naming that key. An unknown key "
        "anywhere is refused too, and a section or key left out takes its default.",
        "",
        "```toml",
        'name = "my-room"',
        "[world]",
        "boundary = { rectangle = [[0, 0], [10, 10]] }",
        "obstacles = [{ circle = { center = [3, 3], radius = 1 } }]",
        "[field]",
        "cells = 128",
        "[evader]",
        'policy = "poisson"      # any other key is an option of the policy',
        "start = [5, 5]",
        "[pursuers]",
        'policy = "surround-block"',
        "ring = { count = 8, radius = 2.0 }",
        "[sim]",
        "steps = 600",
        "```",
        "",
        "## Top level",
        "",
        "| key | what |",
        "|---|---|",
    ]
    sections = {
        "name": 'a string; default `"custom"`',
        "description": 'a string; default `""`',
        "world": "the room, its obstacles or a map (below)",
        "field": "the evasion field's grid and coefficients",
        "evader": "the evader's policy, start and speed; other keys are the policy's options",
        "pursuers": "the team's policy, its starts (`starts`, `ring` or `shell`), speed, radii",
        "sim": "the time step, the number of steps and the seed",
        "starts": "optional: how a tournament draws the starts from its seed",
        "sweep": "optional: values a tournament runs every combination of",
    }
    for key in schema.TOP_KEYS:
        lines.append(f"| `{key}` | {sections.get(key, '')} |")
    lines += [
        "",
        "## `[world]`",
        "",
        "Keys: " + ", ".join(f"`{k}`" for k in schema.WORLD_KEYS) + ". `boundary` is one "
        "shape (default: the rectangle `[[0, 0], [10, 10]]`), `obstacles` a list of shapes "
        "(default none), `map` a ROS map_server / nav2 map file relative to the scenario file "
        "([Worlds](worlds.md)). A shape is a table with one of the keys "
        + ", ".join(f"`{k}`" for k in schema.SHAPE_KINDS)
        + ": `{ circle = { center = [x, y], radius = r } }`, `{ rectangle = [[x0, y0], "
        "[x1, y1]] }`, `{ polygon = [[x, y], ...] }`, `{ box = [[x0, y0, z0], [x1, y1, z1]] "
        "}`, `{ sphere = { center = [x, y, z], radius = r } }`, `{ cylinder = { center = "
        "[x, y], radius = r, z = [z0, z1] } }`. A box or sphere room makes the world 3-D.",
        "",
    ]
    for section in SECTIONS:
        title = {"pursuers.ring": "`pursuers.ring`", "pursuers.shell": "`pursuers.shell`"}
        lines += [f"## {title.get(section, f'`[{section}]`')}", ""]
        if section == "evader":
            lines += [
                "Every other key of `[evader]` is an option of its policy "
                "([Policies](policies.md) lists them with their defaults).",
                "",
            ]
        if section == "pursuers":
            lines += [
                "Give exactly one of `starts`, `ring` and `shell` (3-D only). Every other "
                "key is an option of the team's policy ([Policies](policies.md)).",
                "",
            ]
        if section == "starts":
            lines += [
                "`mode` is one of " + ", ".join(f"`{m!r}`" for m in schema.STARTS_MODES) + ".",
                "",
            ]
        lines += [*_section_table(section), ""]
    lines += [
        "## `[sweep]`",
        "",
        "Each key is a dotted parameter and its value a list of distinct values; a tournament "
        "runs every combination. The parameters that can be swept:",
        "",
        "| parameter | values |",
        "|---|---|",
    ]
    kinds = {"int": "integers ≥ {m}", "positive": "reals > 0", "nonnegative": "reals ≥ 0"}
    for path, (kind, minimum) in SWEEPABLE.items():
        lines.append(f"| `{path}` | {kinds[kind].format(m=minimum)} |")
    lines += [
        "",
        "## Bounds on magnitudes",
        "",
        "Besides its type and sign, every value is held to these bounds (each refused before "
        "anything is allocated, naming the key; [the bounds](bounds.md) explains them). Every "
        f"number given is at most {core_validate.MAX_MAGNITUDE:.0e} in magnitude.",
        "",
        "| constant | value | what it bounds |",
        "|---|---|---|",
    ]
    for name, value, comment in _constants(schema):
        lines.append(f"| `{name}` | {value} | {_escape(comment)} |")
    return "\n".join(lines) + "\n"


# -- the policies -------------------------------------------------------------------------

# pictures of a policy at work, where the documentation has one
PICTURES = {
    ("evader", "poisson-paper"): (
        "demo_trajectories.png",
        "the demo: poisson-paper and random-walk in the ring of eight",
    ),
    ("evader", "poisson"): (
        "cage3d_trajectory.png",
        "the Poisson evader leaves a shell of twelve pursuers in 3-D",
    ),
    ("pursuer", "surround-block"): (
        "demo_team_shape.png",
        "the ring of eight: the team's spread and the evader's gap",
    ),
}


def _rst_to_markdown(text: str) -> str:
    """The docstring's reStructuredText roles and math as Markdown code."""
    text = re.sub(r"\.\. math::\s+(.+?)(?=\s\(|$)", r"`\1`", text)  # a display, as code
    text = re.sub(r":math:`([^`]*)`", r"`\1`", text)
    text = re.sub(r":\w+:`~?(?:[\w.]*\.)?([^`]+)`", r"`\1`", text)
    text = text.replace("``", "`")
    return text


def _docstring_parts(cls) -> tuple[str, dict[str, str]]:
    """(the summary paragraphs, {option: description}) of a class's numpydoc docstring and
    of its ``Options`` dataclass, where it has one."""
    sources = [inspect.getdoc(cls) or ""]
    options = getattr(cls, "Options", None)
    if options is not None:
        sources.append(inspect.getdoc(options) or "")
    described: dict[str, str] = {}
    for doc in sources:
        match = re.search(r"^Parameters\n-+\n(.*?)(?=^\w[\w ]*\n-+\n|\Z)", doc, re.M | re.S)
        if not match:
            continue
        names, body = [], []
        for line in [*match.group(1).splitlines(), "END : end"]:
            head = re.match(r"^(\w+(?:, \w+)*)\s*:", line)
            if head and not line.startswith(" "):
                for name in names:  # "a, b : float" documents both
                    described.setdefault(name, " ".join(b.strip() for b in body))
                names, body = head.group(1).split(", "), []
            elif line.strip():
                body.append(line)
    summary = re.split(r"^\w[\w ]*\n-+\n", sources[0], maxsplit=1, flags=re.M)[0].strip()
    # the first paragraph, and the math blocks left out (the API reference has them)
    first = summary.split("\n\n")[0]
    return _rst_to_markdown(" ".join(first.split())), {
        k: _rst_to_markdown(v) for k, v in described.items()
    }


def _policy_section(kind: str, name: str, described_at: dict) -> list[str]:
    """The section of one policy; ``described_at`` maps a class to the first name whose
    section described its options (a later name of the same class lists its defaults)."""
    cls = policy_class(kind, name)
    preset = preset_of(kind, name)
    summary, described = _docstring_parts(cls)
    lines = [f"### `{name}`", ""]
    where = f"`{cls.__module__}.{cls.__name__}`"
    if preset is not None:
        settings = ", ".join(f"`{k} = {v!r}`" for k, v in preset.options.items())
        lines += [
            f"A preset of {where}: {_rst_to_markdown(preset.summary) or 'other defaults'}"
            + (f" ({settings})" if settings else "")
            + ".",
            "",
        ]
    else:
        lines += [f"{where}.", ""]
    lines += [summary, ""]
    own = f"policies/{kind}-{name}.png"  # docs/hooks/pictures.py draws it
    if (DOCS / own).is_file():
        lines += [f"![{name} at work]({own})", ""]
    picture = PICTURES.get((kind, name))
    if picture is not None:
        lines += [f"![{picture[1]}]({picture[0]})", ""]
    try:
        options = policy_options(kind, name)
    except EvadeError:
        options = {}
    first = described_at.setdefault(cls, name)
    if options and first != name:
        lines += [
            f"The options of [`{first}`](#{first}), with these defaults:",
            "",
            "| option | default |",
            "|---|---|",
        ]
        for option, parameter in options.items():
            default = parameter.default
            shown = "required" if default is inspect.Parameter.empty else f"`{default!r}`"
            lines.append(f"| `{option}` | {shown} |")
        lines.append("")
    elif options:
        lines += ["| option | default | what it does |", "|---|---|---|"]
        for option, parameter in options.items():
            default = parameter.default
            shown = "required" if default is inspect.Parameter.empty else f"`{default!r}`"
            text = _escape(described.get(option, ""))
            lines.append(f"| `{option}` | {shown} | {text} |")
        lines.append("")
    else:
        lines += ["No options.", ""]
    return lines


def policies_page() -> str:
    lines = [
        GENERATED_NOTE,
        "# Policies",
        "",
        "Every registered policy, as the registry lists it when the documentation is built: "
        "its class, the first paragraph of its docstring, and its options with their "
        "defaults (a preset's defaults where the name is a preset). A scenario names a policy "
        "in `[evader] policy = ...` or `[pursuers] policy = ...` and gives options as further "
        "keys of the same section; in Python `make_evader` and `make_pursuers` build them, "
        "and `evade.policies.policy_options(kind, name)` lists the options. The API reference "
        "has the whole docstrings ([API reference](api.md)); how to add a policy is in "
        "[Contributing](contributing.md).",
        "",
    ]
    for kind, title in (("evader", "Evaders"), ("pursuer", "Pursuer teams")):
        lines += [f"## {title}", ""]
        described_at: dict = {}
        for name in policy_names(kind):
            lines += _policy_section(kind, name, described_at)
    return "\n".join(lines) + "\n"


def pages() -> dict[str, str]:
    """The generated pages: {path under docs/: Markdown}."""
    return {"scenario-format.md": scenario_page(), "policies.md": policies_page()}


def on_files(files, config):
    """Put the generated pages among the site's files (MkDocs' hook): the pages as the code
    gives them now, in place of the copies committed under docs/."""
    from mkdocs.structure.files import File

    for path, text in pages().items():
        committed = files.get_file_from_path(path)
        if committed is not None:
            files.remove(committed)
        files.append(File.generated(config, path, content=text))
    return files


DOCS = Path(__file__).resolve().parents[1]


def write(folder: Path = DOCS) -> list[Path]:
    """Write the generated pages under ``folder`` (docs/): the copies the repository keeps
    for readers of the sources; ``tests/test_docs_site.py`` checks they are up to date."""
    written = []
    for path, text in pages().items():
        target = folder / path
        target.write_text(text, encoding="utf-8")
        written.append(target)
    return written


if __name__ == "__main__":
    for target in write():
        print(target)
