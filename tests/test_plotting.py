"""Plots: every function returns a Figure, and the files it writes are valid PNG/GIF."""

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from evade import (
    Circle,
    EvaderConfig,
    FieldConfig,
    PursuersConfig,
    Scenario,
    SimConfig,
    World,
    plotting,
    simulate,
)
from evade.viz import new_figure

ROOM = World(obstacles=[Circle((3.0, 3.0), 1.0)])


def scenario(**kw):
    base = Scenario(
        world=ROOM,
        field=FieldConfig(cells=32),
        evader=EvaderConfig(policy="flee", start=(5.0, 5.0)),
        pursuers=PursuersConfig(
            policy="pure-pursuit", starts=((1.0, 8.0), (8.0, 1.0)), radius=0.5
        ),
        sim=SimConfig(steps=15),
        name="plot-test",
    )
    return base.with_(**kw)


@pytest.fixture(scope="module")
def result():
    return simulate(scenario())


@pytest.fixture(scope="module")
def poisson_result():
    return simulate(scenario(evader={"policy": "poisson"}, sim={"steps": 6}))


@pytest.fixture(scope="module")
def captured_result():
    s = scenario(
        evader={"policy": "straight", "params": {"heading": 0.0}, "start": (5.0, 5.0)},
        pursuers={"starts": ((8.0, 5.0),), "speed": 1.0, "radius": 0.5},
        sim={"steps": 80},
    )
    r = simulate(s)
    assert r.captured
    return r


def png(path):
    with Image.open(path) as im:
        assert im.format == "PNG"
        return im.size


def test_plot_trajectory(result, captured_result, tmp_path):
    fig = plotting.plot_trajectory(result, path=tmp_path / "t.png")
    assert isinstance(fig, Figure)
    w, h = png(tmp_path / "t.png")
    assert w > 300 and h > 300
    fig = plotting.plot_trajectory(captured_result)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any(lbl.startswith("captured at t = ") for lbl in labels)
    assert not list(tmp_path.glob(".*"))  # no temporary files left


def test_plot_trajectory_into_given_axes(result):
    fig = new_figure((4, 4))
    ax = fig.add_subplot()
    assert plotting.plot_trajectory(result, ax=ax) is fig
    assert len(ax.lines) >= 2 + result.pursuers.shape[1]


def test_plot_trajectory_round_room():
    s = scenario(world=World(boundary=Circle((5.0, 5.0), 5.0), obstacles=[Circle((5, 2), 0.8)]))
    fig = plotting.plot_trajectory(simulate(s.with_(sim={"steps": 5})))
    assert isinstance(fig, Figure)


def test_plot_dm_one_and_many(result, poisson_result, tmp_path):
    fig = plotting.plot_dm(result, path=tmp_path / "dm.png")
    assert isinstance(fig, Figure) and len(fig.axes) == 1
    (line, *_) = fig.axes[0].lines
    assert np.allclose(line.get_ydata(), result.dm)
    png(tmp_path / "dm.png")
    both = {"flee": result, "poisson": poisson_result}
    fig = plotting.plot_dm(both)
    assert len(fig.axes) == 1 and len(fig.axes[0].get_legend().get_texts()) >= 3
    fig = plotting.plot_dm(both, layout="side-by-side", path=tmp_path / "side.png")
    assert len(fig.axes) == 2
    w, h = png(tmp_path / "side.png")
    assert w > h
    with pytest.raises(ValueError, match="layout"):
        plotting.plot_dm(result, layout="stacked")


def test_plot_trajectories(result, poisson_result, tmp_path):
    fig = plotting.plot_trajectories(
        {"a": result, "b": poisson_result}, path=tmp_path / "trajectories.png"
    )
    assert len(fig.axes) == 2
    png(tmp_path / "trajectories.png")


def test_plot_field_from_result(poisson_result, tmp_path):
    fig = plotting.plot_field(poisson_result, snapshots=2, path=tmp_path / "f.png")
    assert isinstance(fig, Figure)
    panels = [ax for ax in fig.axes if ax.get_visible() and ax.images]
    assert len(panels) == 2
    V = panels[0].images[0].get_array()
    assert np.ma.isMaskedArray(V) and V.mask.any() and not V.mask.all()  # NaN cells masked
    assert "t = 0.00" in panels[0].get_title()
    w, h = png(tmp_path / "f.png")
    assert w > 400 and h > 200


def test_plot_field_from_states():
    s = scenario()
    states = [((5.0, 5.0), [(1.0, 8.0), (8.0, 1.0)]), ((6.0, 5.0), [(2.0, 7.0), (7.0, 2.0)])]
    states.append(((4.0, 6.0), [(2.5, 6.5), (6.0, 3.0)]))
    fig = plotting.plot_field((s, states))
    assert len([ax for ax in fig.axes if ax.get_visible() and ax.images]) == 3


def test_animate(result, tmp_path):
    path = tmp_path / "a.gif"
    fig = plotting.animate(result, path, frames=10)
    assert isinstance(fig, Figure)
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert im.n_frames == 10
        assert im.size[0] > 200 and im.size[1] > 200
        assert im.info.get("loop") == 0
    assert not list(tmp_path.glob(".*"))


def test_animate_short_run_uses_every_step(poisson_result, tmp_path):
    path = tmp_path / "p.gif"
    plotting.animate(poisson_result, path, frames=120)
    with Image.open(path) as im:
        assert im.n_frames == poisson_result.steps + 1


def test_plots_do_not_need_pyplot():
    fig = new_figure((2, 2))
    assert type(fig.canvas).__name__ == "FigureCanvasAgg"
