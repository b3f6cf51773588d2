"""The optional extras stay optional: evade imports and simulates without the RL extra."""

from __future__ import annotations

import subprocess
import sys


def test_evade_imports_and_runs_without_gymnasium_and_pettingzoo():
    code = (
        "import sys\n"
        "sys.modules['gymnasium'] = None\n"  # an import of it now fails, as if not installed
        "sys.modules['pettingzoo'] = None\n"
        "import evade\n"
        "from evade.envs import register_envs\n"
        "s = evade.load_scenario('open-square').with_(sim=dict(steps=2), field=dict(cells=56))\n"
        "print(evade.simulate(s).steps, register_envs())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["2", "False"]


def test_the_sb3_adapter_module_imports_without_stable_baselines3_and_names_the_extra():
    code = (
        "import sys\n"
        "sys.modules['stable_baselines3'] = None\n"  # as if the train extra were not installed
        "import evade\n"
        "from evade.envs import sb3\n"
        "try:\n"
        "    sb3.make_vec_env('evade/Evade-v0', 2)\n"
        "except evade.EvadeError as e:\n"
        "    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "pip install 'evade[train]'" in out.stdout
