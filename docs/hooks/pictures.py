"""A picture of every registered policy at work, for the policies page.

    python docs/hooks/pictures.py            # writes docs/policies/KIND-NAME.png

Each policy plays one episode (seed 0) of the scenario the policy checker picks for it
(``evade.testing.scenario_for``: two-in-clutter, or a built-in scenario of a learned
checkpoint's team size), an evader against ``pure-pursuit`` and a team against ``flee``, at
most :data:`STEPS` steps; the picture is the run's trajectories
(``evade.plotting.plot_trajectory``).
A policy that cannot be built without options it has no example of (the ``learned``
policies themselves, which need a checkpoint) has no picture. The pictures are committed;
``tests/test_docs_site.py`` checks that every other registered policy has one, so a new
policy's author runs this once.
"""

from __future__ import annotations

from pathlib import Path

DOCS = Path(__file__).resolve().parents[1]
FOLDER = DOCS / "policies"
#: the longest episode drawn (steps of the scenario's dt)
STEPS = 300
#: who each kind plays against in its picture
OPPONENT = {"evader": "pure-pursuit", "pursuer": "flee"}


def picture_name(kind: str, name: str) -> str:
    """The file of a policy's picture, relative to docs/."""
    return f"policies/{kind}-{name}.png"


def drawable(kind: str, name: str) -> dict | None:
    """The options a policy's picture is drawn with, or None for a policy that cannot be
    built without a file made for it (the ``learned`` policies themselves)."""
    from evade.policies.registry import runnable_names

    return {} if name in runnable_names(kind) else None


def draw(kind: str, name: str, folder: Path = FOLDER) -> Path | None:
    """Run ``name`` and write its picture; None where it has none (:func:`drawable`)."""
    import matplotlib

    matplotlib.use("Agg")
    from evade import simulate
    from evade.plotting import plot_trajectory
    from evade.policies import policy_class
    from evade.scenarios.options import with_policies
    from evade.testing import scenario_for

    if drawable(kind, name) is None:
        return None
    s = scenario_for(kind, name, steps=STEPS)
    s = s.with_(field=dict(cells=load_cells(s)))
    example = policy_class(kind, name).example_options(s.world) or {}
    mine = dict(policy=name, params=example)
    other = OPPONENT[kind]
    s = with_policies(s, **({"pursuers": other} if kind == "evader" else {"evader": other}))
    s = s.with_(**({"evader": mine} if kind == "evader" else {"pursuers": mine}))
    result = simulate(s)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{kind}-{name}.png"
    who = f"evader {name} against {other}" if kind == "evader" else f"{name} against {other}"
    plot_trajectory(result, path=path, title=f"{who}, {s.name}")
    return path


def load_cells(s) -> int:
    """The grid of the scenario as shipped (the checker's scenario is made cheap)."""
    from evade import load_scenario

    return int(load_scenario(s.name).field.cells)


def main() -> None:
    from evade.policies import policy_names

    for kind in ("evader", "pursuer"):
        for name in policy_names(kind):
            path = draw(kind, name)
            print(f"{kind} {name}: {path if path is not None else 'no picture (needs a file)'}")


if __name__ == "__main__":
    main()
