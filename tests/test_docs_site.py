"""The README and the documentation site: short, free of issue numbers, every page reachable,
every exported name in the API reference, the generated pages up to date with the code."""

import importlib
import inspect
import os
import pkgutil
import re
import sys
from pathlib import Path

import pytest
import yaml

import evade

os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"
MKDOCS = ROOT / "mkdocs.yml"

# "issue 8", "issues 3 and 8", "Issue 10's", "#23": the tracker's numbers, which mean nothing
# to a reader of the documentation
ISSUE_NUMBER = re.compile(r"\bissues? #?\d+|(?<![\w&#/])#\d+(?![-\w])", re.IGNORECASE)


def _pages() -> dict[str, str]:
    return {p.relative_to(DOCS).as_posix(): p.read_text() for p in DOCS.glob("*.md")}


def _nav_files(nav) -> list[str]:
    out = []
    for item in nav:
        value = next(iter(item.values())) if isinstance(item, dict) else item
        out += _nav_files(value) if isinstance(value, list) else [value]
    return out


def _config() -> dict:
    # mkdocs.yml has no custom tags; the safe loader reads it
    return yaml.safe_load(MKDOCS.read_text())


def _hook():
    sys.path.insert(0, str(DOCS / "hooks"))
    try:
        return importlib.import_module("pages")
    finally:
        sys.path.pop(0)


def test_the_issue_pattern():
    for text in ("issue 8", "issues 3 and 8", "Issue 10's target", "see #23", "(#7)"):
        assert ISSUE_NUMBER.search(text), text
    for text in ("an issue with it", "&#8212;", "model.md#4-discretisation", "(#3-d)", "§4", "C#"):
        assert not ISSUE_NUMBER.search(text), text


def test_readme_is_read_in_five_minutes():
    lines = README.read_text().splitlines()
    assert len(lines) <= 200, f"README.md has {len(lines)} lines, at most 200"
    # it starts with the two commands: the first thing after the title is their code block
    body = [line for line in lines[1:] if line.strip()]
    assert lines[0].startswith("# ") and body[0] == "```sh", body[:2]
    assert body[1].startswith("make demo") and body[2].startswith("make test"), body[1:3]
    # one line where the learned baselines' summary goes, or the summary itself
    assert "docs/learned.md" in README.read_text()


def test_no_issue_numbers_where_users_read():
    texts = {"README.md": README.read_text(), **_pages()}
    for name, text in texts.items():
        found = ISSUE_NUMBER.findall(text)
        assert not found, f"{name} refers to the issue tracker: {found[:5]}"


def test_no_issue_numbers_in_docstrings():
    public = sorted(
        m.name
        for m in pkgutil.walk_packages(evade.__path__, prefix="evade.")
        if not any(part.startswith("_") for part in m.name.split("."))
    )
    bad = []
    for name in ["evade", *public]:
        if name == "evade.envs.sb3":
            continue  # imports Stable-Baselines3 on first use only; its docstrings are plain
        module = importlib.import_module(name)
        docs = [(name, inspect.getdoc(module) or "")]
        for attr, obj in vars(module).items():
            if getattr(obj, "__module__", None) == name and (
                inspect.isclass(obj) or inspect.isfunction(obj)
            ):
                docs.append((f"{name}.{attr}", inspect.getdoc(obj) or ""))
                if inspect.isclass(obj):
                    for member, fn in vars(obj).items():
                        if inspect.isfunction(fn):
                            docs.append((f"{name}.{attr}.{member}", inspect.getdoc(fn) or ""))
        bad += [
            (where, ISSUE_NUMBER.findall(doc)) for where, doc in docs if ISSUE_NUMBER.search(doc)
        ]
    assert not bad, f"docstrings that refer to the issue tracker: {bad[:10]}"


def test_every_page_is_in_the_nav_and_linked_from_the_index():
    config = _config()
    nav = _nav_files(config["nav"])
    pages = set(_pages()) | set(_hook().pages())
    assert sorted(nav) == sorted(set(nav)), "a page is listed twice in mkdocs.yml's nav"
    assert set(nav) == pages, (
        f"pages not in the nav: {sorted(pages - set(nav))}; "
        f"nav entries with no page: {sorted(set(nav) - pages)}"
    )
    assert nav[0] == "index.md"
    index = (DOCS / "index.md").read_text()
    linked = set(re.findall(r"\]\(([\w./-]+\.md)(?:#[\w-]*)?\)", index))
    assert set(nav) - {"index.md"} <= linked, sorted(set(nav) - {"index.md"} - linked)


def test_the_api_reference_has_every_exported_name():
    api = (DOCS / "api.md").read_text()
    listed = re.findall(r"^::: evade\.(\w+)\s*$", api, re.M)
    assert len(listed) == len(set(listed)), "a name is listed twice in docs/api.md"
    missing = set(evade.__all__) - set(listed)
    assert not missing, f"exported but not in docs/api.md: {sorted(missing)}"
    # beyond the exported names, only whole modules (evade.envs, evade.plotting, ...)
    for name in set(listed) - set(evade.__all__):
        assert inspect.ismodule(importlib.import_module(f"evade.{name}")), name


def test_readme_links_resolve():
    text = README.read_text()
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    assert links
    for link in links:
        if "://" in link:
            continue
        assert (ROOT / link).exists(), f"README.md links to {link}, which does not exist"


def test_the_generated_pages_are_up_to_date():
    """docs/scenario-format.md and docs/policies.md are what the hook writes from the code
    (the site is built from the code itself; this keeps the committed copies honest)."""
    for path, text in _hook().pages().items():
        committed = (DOCS / path).read_text()
        assert committed == text, (
            f"docs/{path} is out of date with the code: run `python docs/hooks/pages.py`"
        )


def test_the_scenario_format_page_has_every_key_and_its_bound():
    from evade.scenarios import schema

    page = _hook().scenario_page()
    for keys in (
        schema.FIELD_KEYS,
        schema.EVADER_KEYS,
        schema.PURSUER_KEYS,
        schema.RING_KEYS,
        schema.SHELL_KEYS,
        schema.SIM_KEYS,
        schema.STARTS_KEYS,
    ):
        for key in keys:
            assert f"| `{key}` |" in page, key
    for key in schema.TOP_KEYS + schema.WORLD_KEYS + schema.SHAPE_KINDS:
        assert f"`{key}`" in page, key
    # the bounds are the validator's: a few it is known to hold
    assert "| `cells` | `int` | `128` | integer ≥ 4 |" in page
    assert "| `g` | `float` | `1.0` | ≥ 0 |" in page
    assert "| `dt` | `float` | `0.05` | > 0 |" in page
    assert "| `seed` | `int` | `0` | integer ≥ 0 |" in page
    assert f"| `MAX_PURSUERS` | {schema.MAX_PURSUERS} |" in page


def test_the_policies_page_has_every_policy_and_option():
    from evade.policies import policy_names, policy_options

    page = _hook().policies_page()
    for kind in ("evader", "pursuer"):
        for name in policy_names(kind):
            assert f"### `{name}`" in page, name
            for option, parameter in policy_options(kind, name).items():
                assert f"| `{option}` | `{parameter.default!r}` |" in page, (name, option)


def test_readme_environments_example_runs():
    pytest.importorskip("gymnasium")
    pytest.importorskip("pettingzoo")
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    code = next(b for b in blocks if "gym.make" in b)
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    env, penv = namespace["env"], namespace["penv"]
    obs, reward, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs) and reward == pytest.approx(0.05)
    observations, _ = penv.reset(seed=0)
    assert set(observations) == set(penv.agents) and "evader" not in penv.agents


def test_every_policy_has_its_picture_on_the_policies_page():
    """Each registered policy that can be built without a file made for it (all but the
    ``learned`` policies themselves) has its picture, drawn by docs/hooks/pictures.py, and
    the policies page shows it."""
    from evade.policies import policy_names

    sys.path.insert(0, str(DOCS / "hooks"))
    try:
        pictures = importlib.import_module("pictures")
    finally:
        sys.path.pop(0)
    page = _hook().policies_page()
    drawn = 0
    for kind in ("evader", "pursuer"):
        for name in policy_names(kind):
            if pictures.drawable(kind, name) is None:
                assert name == "learned"
                continue
            rel = pictures.picture_name(kind, name)
            assert (DOCS / rel).is_file(), f"{rel} missing: run `python docs/hooks/pictures.py`"
            assert f"]({rel})" in page, name
            drawn += 1
    assert drawn >= 20
