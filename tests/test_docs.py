"""The runnable examples in the docstrings stay true, and the public API carries them."""

import doctest
import importlib
import inspect
import os
import pkgutil
import re
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")  # examples that plot must not need a display

import evade

# every module of the package whose dotted name has no part starting with "_"
PUBLIC_MODULES = sorted(
    m.name
    for m in pkgutil.walk_packages(evade.__path__, prefix="evade.")
    if not any(part.startswith("_") for part in m.name.split("."))
)

# exported classes and functions that carry no example, and why none would help
NO_EXAMPLE = {
    "EvadeError": "an exception type: evade raises it and users catch it; nothing to call",
    "SolverError": "an exception type (a subclass of EvadeError), raised by a failed solve",
}

EXPORTED = sorted(
    name
    for name in evade.__all__
    if inspect.isclass(getattr(evade, name)) or inspect.isfunction(getattr(evade, name))
)


def test_the_walk_finds_the_package():
    assert {"evade", "evade.fields.poisson", "evade.testing.policies"} <= {
        "evade",
        *PUBLIC_MODULES,
    }
    assert len(PUBLIC_MODULES) > 20


# modules whose examples need an optional extra that `make test` does not install: skipped
# without it (their own suites run them where it is, e.g. `make test-train`)
NEEDS = {"evade.envs.sb3": "stable_baselines3"}


@pytest.mark.parametrize("name", ["evade", *PUBLIC_MODULES])
def test_docstring_examples(name, tmp_path, monkeypatch):
    if name in NEEDS:
        pytest.importorskip(NEEDS[name])
    monkeypatch.chdir(tmp_path)  # examples that write files write them here
    module = importlib.import_module(name)
    failed, _ = doctest.testmod(
        module, optionflags=doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS, report=True
    )
    assert failed == 0, f"{failed} docstring example(s) of {name} failed (see the output)"


@pytest.mark.parametrize("name", [n for n in EXPORTED if n not in NO_EXAMPLE])
def test_every_exported_class_and_function_has_an_example(name):
    obj = getattr(evade, name)
    doc = inspect.getdoc(obj) or ""
    examples = doctest.DocTestParser().get_examples(doc)
    assert examples, (
        f"evade.{name} has no runnable example in its docstring: add one (an `Examples` "
        f"section with `>>>` lines) or, with a reason, list it in NO_EXAMPLE"
    )
    # and test_docstring_examples runs it: it lives in a public module
    assert obj.__module__ in PUBLIC_MODULES or obj.__module__ == "evade", obj.__module__


def test_the_allow_list_is_exact():
    for name, why in NO_EXAMPLE.items():
        assert name in EXPORTED, f"{name} is not exported any more: drop it from NO_EXAMPLE"
        assert len(why) > 20
        doc = inspect.getdoc(getattr(evade, name)) or ""
        assert not doctest.DocTestParser().get_examples(doc), (
            f"{name} has an example now: drop it from NO_EXAMPLE"
        )


def test_readme_python_example_runs(tmp_path, monkeypatch):
    """The README's ten-line example, with a short simulation."""
    readme = Path(__file__).resolve().parents[1] / "README.md"
    code = re.search(r"```python\n(.*?)```", readme.read_text(), re.S).group(1)
    short = code.replace(
        'load_scenario("ring-of-eight")', 'load_scenario("ring-of-eight").with_(sim=dict(steps=5))'
    ).replace("cells=256", "cells=64")
    assert short != code  # the example still has what is shortened here
    monkeypatch.chdir(tmp_path)
    exec(compile(short, "README.md", "exec"), {})
