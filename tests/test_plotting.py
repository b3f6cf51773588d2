"""Plots: what they draw (the run's paths, the room), the Figure they return, and the PNG/GIF
files they write."""

import itertools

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
    # what the panel shows is the run and the room: the paths drawn are the run's, the wall
    # and the obstacle lie on their circles, the corners outside the round wall are shaded,
    # the final discs sit on the pursuers with radius δ, and the axes frame the room
    from matplotlib.patches import Circle as DiscPatch
    from matplotlib.patches import PathPatch

    world = World(boundary=Circle((5.0, 5.0), 5.0), obstacles=[Circle((5, 2), 0.8)])
    r = simulate(scenario(world=world).with_(sim={"steps": 5}))
    fig = plotting.plot_trajectory(r)
    (ax,) = fig.axes
    lines = {ln.get_label(): ln for ln in ax.lines}
    np.testing.assert_array_equal(lines["evader path"].get_xydata(), r.evader)
    np.testing.assert_array_equal(lines["evader start"].get_xydata(), r.evader[:1])
    np.testing.assert_array_equal(lines["evader end"].get_xydata(), r.evader[-1:])
    L = r.pursuers.shape[1]
    red = [ln for ln in ax.lines if ln.get_color() == "tab:red"]
    assert len(red) == L
    for i, ln in enumerate(red):
        np.testing.assert_array_equal(ln.get_xydata(), r.pursuers[:, i])
    (starts,) = ax.collections
    np.testing.assert_array_equal(starts.get_offsets(), r.pursuers[0])
    # the wall: a closed black line on the circle of radius 5 about (5, 5)
    (wall,) = [ln for ln in ax.lines if ln.get_color() == "black" and ln.get_linestyle() == "-"]
    W = wall.get_xydata()
    np.testing.assert_allclose(np.linalg.norm(W - 5.0, axis=1), 5.0, rtol=1e-9)
    np.testing.assert_allclose(W[0], W[-1], atol=1e-9)  # closed
    assert np.ptp(np.arctan2(W[:, 1] - 5.0, W[:, 0] - 5.0)) > 6.0  # all the way round
    # the obstacle: a filled polygon on its circle
    (ob,) = [p for p in ax.patches if type(p).__name__ == "Polygon"]
    V = ob.get_xy()
    np.testing.assert_allclose(np.linalg.norm(V - [5.0, 2.0], axis=1), 0.8, rtol=1e-9)
    # as drawn: the room's corners (outside the round wall) and the obstacle are grey, the
    # free space inside the wall is white
    assert len([p for p in ax.patches if isinstance(p, PathPatch)]) == 1  # the shade
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(int)

    def pixel(x, y):
        px, py = ax.transData.transform((x, y))
        return img[round(img.shape[0] - py), round(px)]

    grey = np.full(3, round(0.6 * 255))
    for corner in [(0.3, 0.3), (9.7, 9.7), (0.3, 9.7), (9.7, 0.3), (5.0, 2.0)]:
        np.testing.assert_allclose(pixel(*corner), grey, atol=2)
    for inside in [(5.0, 8.0), (2.0, 5.0), (8.0, 6.5), (5.0, 3.3)]:
        np.testing.assert_array_equal(pixel(*inside), [255, 255, 255])
    # a disc of radius δ on each pursuer's last position
    discs = [p for p in ax.patches if isinstance(p, DiscPatch)]
    np.testing.assert_array_equal([d.center for d in discs], r.pursuers[-1])
    assert all(d.radius == r.scenario.pursuers.radius for d in discs)
    # the axes: the room's bounds, padded alike on every side by less than a twentieth
    x0, y0, x1, y1 = world.bounds
    (a0, a1), (b0, b1) = ax.get_xlim(), ax.get_ylim()
    pad = x0 - a0
    assert 0.0 < pad < 0.05 * (x1 - x0)
    np.testing.assert_allclose([a1 - x1, y0 - b0, b1 - y1], pad)
    assert ax.get_aspect() == 1.0
    assert not r.captured
    assert not any(lbl.get_text().startswith("captured") for lbl in ax.get_legend().get_texts())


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


def test_plot_field_draws_the_field_the_evader_solved():
    # with reach (the planar default) the panels solve for the grown discs the evader saw:
    # more masked cells than the plain field's, the same for reach = 0
    from evade import load_scenario

    s = load_scenario("ring-of-eight").with_(field=dict(cells=64), sim=dict(steps=40))
    masked = {}
    for reach in (0.25, 0.0):
        r = simulate(s.with_(evader=dict(params={**s.evader.params, "reach": reach})))
        fig = plotting.plot_field(r, steps=[40])
        V = next(ax for ax in fig.axes if ax.images).images[0].get_array()
        masked[reach] = int(V.mask.sum())
        assert ("dashed" in fig.get_suptitle()) == (reach > 0)
    assert masked[0.25] > masked[0.0]


def test_plot_field_with_seen_speeds_draws_the_discs_of_the_run():
    # reach_speed = "seen" sizes a disc by its pursuer's fastest speed so far: the panel for
    # step k solves for the discs the evader itself solves for at that step, not for the
    # pursuers' speeds of that step alone (the README's ring slows down as it closes)
    from evade import Engine, PoissonField, load_scenario

    s = load_scenario("ring-of-eight").with_(field=dict(cells=64), sim=dict(steps=40))
    s = s.with_(evader=dict(params={**s.evader.params, "reach": 1.0, "reach_speed": "seen"}))
    eng = Engine(s, stop_on_capture=False)
    eng.reset()
    for _ in range(30):
        eng.step()
    st = eng.state
    field = PoissonField.from_config(s.world, s.field)

    def masked(discs):
        return int(np.count_nonzero(~np.isfinite(field.solve(*discs).grid.V)))

    now = eng.evader.reach_discs(
        st.evader, st.pursuers, speeds=np.linalg.norm(st.pursuer_velocities, axis=1)
    )
    assert masked(eng.evader.discs_for(st)) > masked(now) + 20
    fig = plotting.plot_field(simulate(s), steps=[30])
    V = next(ax for ax in fig.axes if ax.images).images[0].get_array()
    assert int(V.mask.sum()) == masked(eng.evader.discs_for(st))


@pytest.mark.parametrize("policy", ["poisson-strong", "poisson", "poisson-paper"])
def test_plot_field_draws_the_discs_the_run_recorded(policy):
    # a preset's grown discs are drawn as the run solved for them (Result.discs), not
    # rebuilt for the plain ``poisson``; a Result without recorded discs (read back from
    # files) rebuilds them from the scenario's own evader, preset included
    import dataclasses

    from matplotlib.patches import Circle as MplCircle

    from evade import load_scenario

    s = load_scenario("ring-of-eight").with_(
        field=dict(cells=64), sim=dict(steps=30), evader=dict(policy=policy)
    )
    r = simulate(s)
    C, R = r.discs
    grown = policy != "poisson-paper"
    assert bool(np.any(R[20] > s.pursuers.radius)) == grown
    for res in (r, dataclasses.replace(r, discs=None)):
        fig = plotting.plot_field(res, steps=[20])
        ax = next(ax for ax in fig.axes if ax.images)
        dashed = [p for p in ax.patches if isinstance(p, MplCircle) and p.get_linestyle() == "--"]
        if grown:
            got = sorted((round(p.center[0], 9), round(p.center[1], 9), round(p.radius, 9))
                         for p in dashed)  # fmt: skip
            want = sorted((round(c[0], 9), round(c[1], 9), round(float(q), 9))
                          for c, q in zip(C[20], R[20], strict=True))  # fmt: skip
            assert got == want
        else:
            assert not dashed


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
        assert im.size == (int(5.4 * 72), int(5.7 * 72))  # the default dpi, 72
    assert not list(tmp_path.glob(".*"))
    plotting.animate(result, tmp_path / "small.gif", frames=2, dpi=40)
    with Image.open(tmp_path / "small.gif") as im:
        assert im.size == (216, 228) and im.n_frames == 2


def test_animate_short_run_uses_every_step(poisson_result, tmp_path):
    path = tmp_path / "p.gif"
    plotting.animate(poisson_result, path, frames=120)
    with Image.open(path) as im:
        assert im.n_frames == poisson_result.steps + 1


def test_plots_do_not_need_pyplot():
    fig = new_figure((2, 2))
    assert type(fig.canvas).__name__ == "FigureCanvasAgg"


# ---------------------------------------------------------------------------------------------
# the 3-D animation


def scenario_3d(**kw):
    from evade import Box, Cylinder, Sphere

    base = Scenario(
        world=World(
            boundary=Box((0, 0, 0), (10, 10, 4)),
            obstacles=[Sphere((3.0, 7.0, 2.0), 0.8), Cylinder((7.0, 3.0), 0.6, (0.0, 4.0))],
        ),
        field=FieldConfig(cells=16),
        evader=EvaderConfig(policy="flee", start=(5.0, 5.0, 2.0)),
        pursuers=PursuersConfig(
            policy="pure-pursuit", starts=((1.0, 1.0, 1.0), (9.0, 9.0, 3.0)), radius=0.5
        ),
        sim=SimConfig(dt=0.1, steps=12),
        name="plot-test-3d",
    )
    return base.with_(**kw)


@pytest.fixture(scope="module")
def result_3d():
    return simulate(scenario_3d())


@pytest.fixture(scope="module")
def poisson_result_3d():
    r = simulate(
        scenario_3d(
            evader={"policy": "poisson", "params": {"mode": "gradient"}},
            pursuers={"radius": 1.0},  # resolved by the 16-cell grid (h = 0.625)
            sim={"steps": 4},
        )
    )
    assert np.isfinite(r.equilibrium[0]).all()
    return r


@pytest.fixture(scope="module")
def captured_result_3d():
    r = simulate(
        scenario_3d(
            evader={"policy": "straight", "params": {"heading": 0.0}, "start": (5.0, 5.0, 2.0)},
            pursuers={"starts": ((8.0, 5.0, 2.0),), "speed": 1.0},
            sim={"steps": 80},
        )
    )
    assert r.captured and r.steps < 80
    return r


def gif_frames(path):
    """The frames of a GIF as RGB arrays, and each frame's duration in ms."""
    frames, durations = [], []
    with Image.open(path) as im:
        assert im.format == "GIF" and im.info.get("loop") == 0
        for k in range(im.n_frames):
            im.seek(k)
            durations.append(im.info.get("duration"))
            frames.append(np.asarray(im.convert("RGB"), dtype=np.int16))
    return frames, durations


def artist(fig, gid):
    (found,) = [a for a in fig.findobj() if a.get_gid() == gid]
    return found


def test_animate_3d_writes_a_gif_with_the_frames_asked_for(result_3d, tmp_path):
    from evade.viz import plots3d

    path = tmp_path / "a3.gif"
    fig = plotting.animate(result_3d, path, frames=7, fps=10.0)  # dispatches on world.dim
    assert isinstance(fig, Figure) and fig.axes[0].name == "3d"
    frames, durations = gif_frames(path)
    assert len(frames) == 7
    assert frames[0].shape == (432, 432, 3)  # 6 x 6 inches at the default dpi = 72
    assert durations[:-1] == [100] * 6 and durations[-1] == 1000  # the last frame is held
    # the view turns by TURN_RATE degrees per second of playback
    turned = plots3d.VIEW_AZIMUTH + plots3d.TURN_RATE / 10.0 * 6
    assert fig.axes[0].azim == pytest.approx(turned)
    # the returned figure shows the last frame: the whole evader path, the pursuers now
    E, P = result_3d.evader, result_3d.pursuers
    assert np.allclose(np.array(artist(fig, "evader-path").get_data_3d()).T, E)
    assert np.allclose(np.array(artist(fig, "pursuers").get_data_3d()).T, P[-1])
    trails = np.array(artist(fig, "pursuer-trails").get_data_3d()).T
    assert np.isnan(trails).any(axis=1).sum() == P.shape[1]  # one trail per pursuer
    assert f"t = {result_3d.times[-1]:6.2f}" in artist(fig, "clock").get_text()
    assert not list(tmp_path.glob(".*"))  # no temporary files left
    # the dpi argument sets the size of the frames
    plotting.animate(result_3d, tmp_path / "small.gif", frames=2, dpi=40)
    with Image.open(tmp_path / "small.gif") as im:
        assert im.size == (240, 240) and im.n_frames == 2


def test_animate_3d_frames_differ_because_the_agents_move(result_3d, tmp_path, monkeypatch):
    from evade.viz import plots3d

    monkeypatch.setattr(plots3d, "TURN_RATE", 0.0)  # a still camera: only the agents change
    path = tmp_path / "still.gif"
    fig = plotting.animate(result_3d, path, frames=4)
    assert fig.axes[0].azim == pytest.approx(plots3d.VIEW_AZIMUTH)
    frames, _ = gif_frames(path)
    assert len(frames) == 4
    for a, b in itertools.pairwise(frames):
        changed = np.any(a != b, axis=2)[60:]  # below the title and the clock text
        assert changed.sum() > 20  # the agents' pixels change from frame to frame ...
        assert changed.mean() < 0.2  # ... but the room stays where it is


def test_animate_3d_short_run_uses_every_step(poisson_result_3d, tmp_path):
    path = tmp_path / "p3.gif"
    fig = plotting.animate(poisson_result_3d, path)  # 120 frames asked, 5 steps recorded
    with Image.open(path) as im:
        assert im.n_frames == poisson_result_3d.steps + 1
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "equilibrium N(t)" in labels and "captured" not in labels


def test_animate_3d_marks_the_capture(captured_result_3d, tmp_path):
    fig = plotting.animate(captured_result_3d, tmp_path / "c3.gif", frames=5)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "captured" in labels and "equilibrium N(t)" not in labels  # straight: no field
    star = np.array(artist(fig, "capture").get_data_3d()).T
    assert np.allclose(star, captured_result_3d.evader[-1:])
    assert artist(fig, "clock").get_text().endswith("CAPTURED")
    assert np.array(artist(fig, "equilibrium").get_data_3d()).size == 0


@pytest.mark.parametrize("where", ["drawing", "saving"])
def test_animate_3d_leaves_nothing_behind_on_error(result_3d, tmp_path, monkeypatch, where):
    path = tmp_path / "a.gif"
    path.write_bytes(b"the previous animation")
    if where == "drawing":
        calls = []

        def fromarray(*args, **kwargs):
            calls.append(1)
            if len(calls) == 3:
                raise RuntimeError("boom")
            return real(*args, **kwargs)

        real = Image.fromarray
        monkeypatch.setattr(Image, "fromarray", fromarray)
    else:

        def save(self, fp, *args, **kwargs):
            with open(fp, "wb") as fh:
                fh.write(b"GIF89a half")  # a partial file under the temporary name
            raise OSError("disk full")

        monkeypatch.setattr(Image.Image, "save", save)
    with pytest.raises((RuntimeError, OSError)):
        plotting.animate(result_3d, path, frames=6)
    assert path.read_bytes() == b"the previous animation"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif"]


def test_animate_3d_refuses_a_2d_result(result):
    from evade.plotting import animate_3d

    with pytest.raises(ValueError, match="3-D world"):
        animate_3d(result, "never.gif")


def test_field_slices_solve_for_the_balls_the_run_recorded():
    # in 3-D the grown balls (reach) are drawn as the run solved for them
    from evade import PoissonField, load_scenario

    s = load_scenario("cage-3d").with_(sim=dict(steps=4), evader=dict(params={"reach": 0.5}))
    r = simulate(s, stop_on_capture=False)
    C, R = r.discs
    assert np.all(R[3] >= s.pursuers.radius) and np.any(R[3] > s.pursuers.radius)
    fig = plotting.plot_field_slices(r, step=3)
    field = PoissonField.from_config(s.world, s.field)
    want = field.solve(C[3], R[3]).V
    k = int(np.clip(np.floor((r.evader[3][2] - field.origin[2]) / field.h), 0, field.nz - 1))
    got = fig.axes[0].images[0].get_array()
    np.testing.assert_array_equal(np.ma.filled(got, np.nan), want[k])
