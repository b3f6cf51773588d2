"""The runnable examples in the public docstrings stay true."""

import doctest
import importlib

import pytest

MODULES = [
    "evade.geometry.shapes",
    "evade.geometry.world",
    "evade.fields.poisson",
    "evade.fields.harmonic",
    "evade.sim.config",
    "evade.policies.builtin",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    failed, tried = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert failed == 0
    if name != "evade.policies.builtin":
        assert tried > 0  # the module does carry examples


def test_readme_python_example_runs():
    """The README's ten-line example, with a short simulation."""
    import re
    from pathlib import Path

    readme = Path(__file__).resolve().parents[1] / "README.md"
    code = re.search(r"```python\n(.*?)```", readme.read_text(), re.S).group(1)
    code = code.replace(
        'load_scenario("ring-of-eight")', 'load_scenario("ring-of-eight").with_(sim=dict(steps=5))'
    )
    code = code.replace("cells=256", "cells=64")
    exec(compile(code, "README.md", "exec"), {})
