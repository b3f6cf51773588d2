"""Occupancy-grid worlds: ROS map_server / nav2 maps read as map_server reads them."""

import pickle
import tomllib

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from evade import (
    EvadeError,
    OccupancyGrid,
    PoissonField,
    World,
    cli,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    scenario_to_toml,
    simulate,
)
from evade.geometry.occupancy import map_cells
from evade.scenarios import builtin_dir

MAPS = builtin_dir() / "maps"
SHIPPED = ["depot", "tb3_sandbox"]


def reference_cells(yaml_path):
    """map_server's rule, written out independently, one pixel at a time (grey images)."""
    meta = yaml.safe_load(yaml_path.read_text())
    img = np.array(Image.open(yaml_path.parent / meta["image"]).convert("L"), dtype=float)
    rows, cols = img.shape
    out = np.empty((rows, cols), dtype=int)
    for r in range(rows):
        for c in range(cols):
            v = img[r, c]
            p = v / 255.0 if meta["negate"] else (255.0 - v) / 255.0
            cell = 100 if p > meta["occupied_thresh"] else 0 if p < meta["free_thresh"] else -1
            out[rows - 1 - r, c] = cell  # the image's top row is the map's largest y
    return out


@pytest.mark.parametrize("name", SHIPPED)
def test_loader_matches_map_server_on_every_pixel(name):
    path = MAPS / f"{name}.yaml"
    w = World.from_map(path)
    np.testing.assert_array_equal(w.grid.cells, reference_cells(path))
    meta = yaml.safe_load(path.read_text())
    rows, cols = w.grid.shape
    x0, y0 = meta["origin"][:2]
    h = meta["resolution"]
    assert w.grid.bounds == pytest.approx((x0, y0, x0 + cols * h, y0 + rows * h))
    # the room: the free cells' rectangle, a pixel wider, inside the map
    i, j = np.nonzero(w.grid.free)
    bx0, by0, bx1, by1 = w.bounds
    assert bx0 == pytest.approx(max(x0, x0 + (j.min() - 1) * h))
    assert by0 == pytest.approx(max(y0, y0 + (i.min() - 1) * h))
    assert by1 == pytest.approx(min(y0 + rows * h, y0 + (i.max() + 2) * h))
    assert x0 - 1e-9 <= bx0 < bx1 <= x0 + cols * h + 1e-9
    # the same free space as the whole map's rectangle
    whole = World(boundary=w.grid.rectangle, grid=w.grid)
    rng = np.random.default_rng(0)
    P = np.column_stack(
        [rng.uniform(x0, x0 + cols * h, 4000), rng.uniform(y0, y0 + rows * h, 4000)]
    )
    np.testing.assert_array_equal(w.contains(P), whole.contains(P))
    # a free pixel centre is in the free space, an occupied one is not
    i, j = np.nonzero(w.grid.cells == 100)
    centres = np.column_stack([x0 + (j + 0.5) * h, y0 + (i + 0.5) * h])
    assert not w.contains(centres).any()
    i, j = np.nonzero(w.grid.free)
    centres = np.column_stack([x0 + (j + 0.5) * h, y0 + (i + 0.5) * h])
    assert (w.signed_distance(centres) <= -0.5 * h + 1e-12).all()


def test_colour_alpha_negate_and_scale_follow_map_server():
    rng = np.random.default_rng(1)
    px = rng.integers(0, 256, size=(7, 9, 4)).astype(np.uint8)
    px[0, 0, 3] = 255
    for negate in (False, True):
        for mode in ("trinary", "scale"):
            got = map_cells(px, negate=negate, occupied_thresh=0.6, free_thresh=0.3, mode=mode)
            for r in range(7):
                for c in range(9):
                    rgb, a = px[r, c, :3].astype(float), float(px[r, c, 3])
                    v = (rgb.sum() + a) / 4 if mode == "trinary" else rgb.sum() / 3
                    p = v / 255 if negate else (255 - v) / 255
                    if p > 0.6:
                        want = 100
                    elif p < 0.3:
                        want = 0
                    elif mode == "trinary" or a != 255:
                        want = -1
                    else:
                        want = round((p - 0.3) / 0.3 * 100)
                    assert got[6 - r, c] == want, (r, c, negate, mode)


def write_map(folder, pixels, **meta):
    folder.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.asarray(pixels, dtype=np.uint8)).save(folder / "m.png")
    doc = {
        "image": "m.png",
        "resolution": 0.1,
        "origin": [0.0, 0.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.25,
    }
    doc.update(meta)
    doc = {k: v for k, v in doc.items() if v is not None}
    (folder / "m.yaml").write_text(yaml.safe_dump(doc))
    return folder / "m.yaml"


def square_room(n=40, block=(15, 25)):
    """White n x n pixels with a black square block (image rows/cols a..b)."""
    px = np.full((n, n), 254, dtype=np.uint8)
    a, b = block
    px[a:b, a:b] = 0
    return px


BAD_MAPS = [
    ({"image": "nothing.png"}, "world.map.image: no file"),
    ({"resolution": 0}, "world.map.resolution: must be positive, got 0"),
    ({"resolution": -0.05}, "world.map.resolution: must be positive"),
    ({"resolution": None}, "world.map.resolution: missing"),
    ({"image": None}, "world.map.image: missing"),
    ({"origin": None}, "world.map.origin: missing"),
    ({"occupied_thresh": None}, "world.map.occupied_thresh: missing"),
    ({"free_thresh": None}, "world.map.free_thresh: missing"),
    ({"negate": None}, "world.map.negate: missing"),
    ({"colour": 3}, "world.map.colour: unknown key"),
    ({"occupied_thresh": 1.5}, "world.map.occupied_thresh: must be in [0, 1]"),
    ({"free_thresh": -0.1}, "world.map.free_thresh: must be in [0, 1]"),
    ({"free_thresh": 0.7}, "world.map.free_thresh: must be below occupied_thresh"),
    ({"free_thresh": 0.65}, "world.map.free_thresh: must be below occupied_thresh"),
    ({"origin": [0.0, 0.0, 0.5]}, "world.map.origin: a rotated map"),
    ({"origin": [0.0, 0.0]}, "world.map.origin: expected [x, y, yaw]"),
    ({"mode": "raw"}, 'world.map.mode: "raw" is not supported'),
    ({"negate": 2}, "world.map.negate: expected 0 or 1"),
]


@pytest.mark.parametrize(("change", "phrase"), BAD_MAPS)
def test_bad_map_gives_one_line_naming_the_field(tmp_path, change, phrase):
    path = write_map(tmp_path, square_room(), **change)
    with pytest.raises(EvadeError) as info:
        World.from_map(path)
    msg = str(info.value)
    assert msg.startswith(phrase) and "\n" not in msg


def test_unreadable_image_and_bad_yaml(tmp_path):
    path = write_map(tmp_path, square_room())
    (tmp_path / "m.png").write_bytes(b"not an image at all")
    with pytest.raises(EvadeError, match=r"^world.map.image: cannot read .* as an image"):
        World.from_map(path)
    (tmp_path / "m.yaml").write_text("image: [unclosed\n")
    with pytest.raises(EvadeError, match=r"^world.map: invalid YAML"):
        World.from_map(path)
    with pytest.raises(EvadeError, match=r"^world.map: no file"):
        World.from_map(tmp_path / "missing.yaml")


SCENARIO = """
name = "m"
[world]
map = "{map}"
[field]
cells = 96
[evader]
policy = "poisson"
start = {start}
[pursuers]
policy = "pure-pursuit"
starts = [[0.5, 0.5]]
radius = 0.2
capture_radius = 0.1
[sim]
steps = 5
"""


def test_map_path_is_relative_to_the_scenario_and_writes_back(tmp_path):
    write_map(tmp_path / "maps", square_room())
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(map="maps/m.yaml", start="[3.5, 3.5]"))
    s = load_scenario(scen)
    assert s.world.grid.shape == (40, 40)
    assert scenario_from_dict(scenario_to_dict(s)) == s
    assert scenario_from_dict(tomllib.loads(scenario_to_toml(s))) == s
    assert pickle.loads(pickle.dumps(s.world)) == s.world


@pytest.mark.parametrize(
    ("start", "phrase"),
    [
        ("[2.0, 2.0]", "evader.start: (2, 2) is in an occupied cell of world.map"),
        ("[5.0, 2.0]", "evader.start: (5, 2) is outside world.map"),
    ],
)
def test_start_in_a_blocked_cell(tmp_path, start, phrase):
    write_map(tmp_path, square_room())
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(map="m.yaml", start=start))
    with pytest.raises(EvadeError) as info:
        load_scenario(scen)
    assert str(info.value).startswith(phrase)


def test_start_in_an_unknown_cell_of_the_arena():
    d = scenario_to_dict(load_scenario("tb3-arena"))
    d["evader"]["start"] = [5.0, 5.0]
    with pytest.raises(EvadeError, match=r"^evader.start: \(5, 5\) is in an unknown cell"):
        scenario_from_dict(d)


@pytest.mark.parametrize(
    ("change", "phrase"),
    [
        ({"resolution": 0}, "world.map.resolution: must be positive"),
        ({"origin": [1.0, 0.0, 1.57]}, "world.map.origin: a rotated map"),
        ({"free_thresh": 0.9}, "world.map.free_thresh: must be below"),
        ({"image": "gone.pgm"}, "world.map.image: no file"),
        ({}, "evader.start: (2, 2) is in an occupied cell of world.map"),
    ],
)
def test_cli_bad_map_exits_2_and_writes_nothing(capsys, tmp_path, change, phrase):
    write_map(tmp_path / "maps", square_room(), **change)
    scen = tmp_path / "s.toml"
    scen.write_text(SCENARIO.format(map="maps/m.yaml", start="[2.0, 2.0]"))
    out_dir = tmp_path / "out"
    code = cli.main(["run", str(scen), "--out", str(out_dir)])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert lines[0].startswith(f"evade: error: {phrase}")
    assert not out_dir.exists()


def test_signed_distance_of_a_square_block_within_a_pixel():
    h = 0.1
    g = OccupancyGrid(np.where(square_room() == 0, 100, 0)[::-1], resolution=h)
    w = World(grid=g)
    rng = np.random.default_rng(0)
    P = rng.uniform(0.0, 4.0, size=(4000, 2))
    # exact: the room's walls and the block [1.5, 2.5]^2 (image rows 15..25 of 40)
    d = np.abs(P - 2.0) - 0.5
    to_block = np.hypot(np.maximum(d[:, 0], 0), np.maximum(d[:, 1], 0)) + np.minimum(
        d.max(axis=1), 0
    )
    to_wall = np.minimum(P, 4.0 - P).min(axis=1)
    exact = np.maximum(-to_wall, -to_block)
    err = np.abs(w.signed_distance(P) - exact)
    assert err.max() < h
    # near a flat side the zero level is exactly on the pixel edge
    assert abs(float(w.signed_distance([[1.5, 2.0]])[0])) < 1e-12
    # Lipschitz (sqrt 2 at most, from the bilinear pieces) and the gradient is the normal
    Q = P + rng.normal(scale=0.03, size=P.shape)
    ratio = np.abs(w.signed_distance(Q) - w.signed_distance(P)) / np.linalg.norm(Q - P, axis=1)
    assert ratio.max() <= np.sqrt(2) + 1e-9
    G = g.gradient(P)
    N = w.normal(P)
    norm = np.linalg.norm(G, axis=1, keepdims=True)
    away = (np.abs((P - 0.05) / h - np.round((P - 0.05) / h)) > 1e-3).all(axis=1)
    ok = (norm[:, 0] > 0.1) & away  # off the lines through pixel centres, where pieces meet
    np.testing.assert_allclose(G[ok] / norm[ok], N[ok], atol=1e-5)


def test_field_heading_is_continuous_as_a_pursuer_moves_sub_pixel():
    w = World.from_map(MAPS / "depot.yaml")
    field = PoissonField(w, cells=96)
    evader = np.array([[10.0, 7.5]])
    h = w.grid.resolution
    headings = []
    for k in range(11):
        p = np.array([[4.0 + 0.1 * h * k, 5.0 + 0.03 * h * k]])
        g = field.solve(p, 0.5).gradient(evader)[0]
        headings.append(np.arctan2(g[1], g[0]))
    steps = np.abs(np.diff(np.unwrap(headings)))
    assert steps.max() < np.radians(0.5)
    # and smooth: the steps change slowly
    assert np.abs(np.diff(steps)).max() < np.radians(0.2)


@pytest.mark.parametrize("name", ["depot", "tb3-arena"])
def test_short_run_on_each_builtin_map_stays_in_free_cells(name):
    s = load_scenario(name).with_(sim=dict(steps=60))
    r = simulate(s)
    g = s.world.grid
    pts = np.vstack([np.asarray(r.evader).reshape(-1, 2), np.asarray(r.pursuers).reshape(-1, 2)])
    i, j = g.cell_of(pts)
    assert (i >= 0).all()
    assert (g.cells[i, j] == 0).all()
    assert (s.world.signed_distance(pts) <= 0).all()


# -- the exact signed distance of the union of the blocked squares -------------------------


def square_union_distance(grid, P):
    """Brute force: the signed distance of the union of ALL blocked squares (and the outside)."""
    free = np.pad(grid.free, 1, constant_values=False)
    h, (x0, y0) = grid.resolution, grid.origin
    ii, jj = np.mgrid[0 : free.shape[0], 0 : free.shape[1]]
    lo = np.stack([x0 + (jj - 1) * h, y0 + (ii - 1) * h], axis=-1)
    xmin, ymin, xmax, ymax = grid.bounds
    out = []
    for p in np.asarray(P, dtype=float):
        gap = np.maximum(np.maximum(lo - p, p - (lo + h)), 0.0)
        dist = np.hypot(gap[..., 0], gap[..., 1])
        to_blocked, to_free = dist[~free].min(), dist[free].min()
        on_map = xmin <= p[0] <= xmax and ymin <= p[1] <= ymax
        out.append(-to_blocked if on_map and to_blocked > 0 else to_free)
    return np.array(out)


def random_grid(seed, shape, density):
    rng = np.random.default_rng(seed)
    cells = np.where(rng.random(shape) < density, 0, rng.choice([100, -1, 50], size=shape))
    cells.flat[rng.integers(cells.size)] = 0
    h = float(rng.choice([0.05, 0.3, 1.0]))
    return OccupancyGrid(cells, resolution=h, origin=tuple(rng.normal(size=2))), rng


@pytest.fixture(params=["numba", "numpy"])
def search(request, monkeypatch):
    """Both the compiled distance search and its NumPy reference."""
    if request.param == "numba":
        pytest.importorskip("numba")
    monkeypatch.setattr(OccupancyGrid, "use_numba", request.param == "numba")
    return request.param


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    shape=st.tuples(st.integers(1, 9), st.integers(1, 9)),
    density=st.floats(0.1, 0.95),
)
def test_signed_distance_is_that_of_the_blocked_squares(seed, shape, density):
    g, rng = random_grid(seed, shape, density)
    x0, y0, x1, y1 = g.bounds
    m = 2.5 * g.resolution
    P = np.column_stack([rng.uniform(x0 - m, x1 + m, 60), rng.uniform(y0 - m, y1 + m, 60)])
    exact = square_union_distance(g, P)
    assert (exact < 0).any() or (exact > 0).any()
    for use in (True, False):
        g2 = OccupancyGrid(g.cells, g.resolution, g.origin)
        object.__setattr__(g2, "use_numba", use)  # a frozen dataclass
        np.testing.assert_allclose(g2.signed_distance(P), exact, rtol=0, atol=1e-12)


def test_zero_level_is_on_the_pixel_edges_and_corners_are_not_cut(search):
    # an L-shaped block: a convex corner at (3, 3) (pixel units), a concave one at (2, 2)
    cells = np.zeros((6, 6), dtype=int)
    cells[1:3, 1:3] = 100
    cells[1:5, 1] = 100
    cells[3, 4] = -1  # and one unknown pixel on its own
    g = OccupancyGrid(cells, resolution=0.1, origin=(-0.3, 0.2))
    h, (x0, y0) = g.resolution, g.origin
    free = np.pad(g.free, 1, constant_values=False)  # the outside is blocked
    edges, inside = [], []
    for i, j in zip(*np.nonzero(~free), strict=True):
        r, c = i - 1, j - 1  # map pixel
        lo = np.array([x0 + c * h, y0 + r * h])
        for di, dj in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            ni, nj = i + di, j + dj
            if 0 <= ni < free.shape[0] and 0 <= nj < free.shape[1] and free[ni, nj]:
                edges.append(lo + h * (0.5 + 0.5 * np.array([dj, di])))
        eps = 1e-9 * h
        box = np.array([[eps, eps], [h - eps, eps], [eps, h - eps], [h - eps, h - eps]])
        inside.extend(lo + box)  # just inside each corner of the pixel
        inside.append(lo + 0.5 * h)
    assert len(edges) > 20
    np.testing.assert_allclose(g.signed_distance(np.array(edges)), 0.0, atol=1e-12)
    assert (g.signed_distance(np.array(inside)) > 0).all()
    # the convex corner of the block: diagonally off it the distance is to the corner point
    corner = np.array([x0 + 3 * h, y0 + 3 * h])
    for t in (1e-9, 1e-4, 0.3):
        p = corner + t * h * np.array([1.0, 1.0])
        assert g.signed_distance(p[None])[0] == pytest.approx(-np.sqrt(2) * t * h, rel=1e-9)
        p = corner - t * h * np.array([1.0, 1.0])
        assert g.signed_distance(p[None])[0] > 0
    # free pixels strictly inside: negative; the map's outer edges: zero where free inside
    assert g.signed_distance([[x0 + 0.5 * h, y0 + 0.5 * h]])[0] == pytest.approx(-0.5 * h)
    assert g.signed_distance([[x0, y0 + 0.5 * h]])[0] == pytest.approx(0.0, abs=1e-15)


def test_signed_distance_is_1_lipschitz_and_grows_off_the_map(search):
    g, rng = random_grid(7, (30, 40), 0.7)
    x0, y0, x1, y1 = g.bounds
    P = np.column_stack([rng.uniform(x0 - 1, x1 + 1, 3000), rng.uniform(y0 - 1, y1 + 1, 3000)])
    for scale in (1e-3, 0.3, 2.0, 10.0):
        Q = P + rng.normal(scale=scale * g.resolution, size=P.shape)
        dist = np.linalg.norm(Q - P, axis=1)
        change = np.abs(g.signed_distance(Q) - g.signed_distance(P))
        assert (change <= dist * (1 + 1e-9) + 1e-12).all()
    # off the map: positive, and growing as the point moves away
    far = np.array([[x1 + 1.0, y0], [x1 + 5.0, y0], [x1 + 50.0, y0], [x0 - 500.0, y1 + 500.0]])
    d = g.signed_distance(far)
    assert (d > 0).all() and (np.diff(d[:3]) > 0).all() and d[3] > 700


def test_gradient_is_the_unit_direction_and_matches_differences(search):
    g, rng = random_grid(3, (25, 25), 0.75)
    x0, y0, x1, y1 = g.bounds
    P = np.column_stack([rng.uniform(x0 - 0.5, x1 + 0.5, 2000), rng.uniform(y0, y1, 2000)])
    G = g.gradient(P)
    e = 1e-6 * g.resolution
    ex, ey = np.array([e, 0.0]), np.array([0.0, e])
    fd = np.column_stack(
        [
            (g.signed_distance(P + ex) - g.signed_distance(P - ex)) / (2 * e),
            (g.signed_distance(P + ey) - g.signed_distance(P - ey)) / (2 * e),
        ]
    )
    np.testing.assert_allclose(np.linalg.norm(G, axis=1), 1.0, atol=1e-12)
    # away from ties (where the differences see two squares), they agree
    smooth = np.linalg.norm(fd, axis=1) > 1 - 1e-6
    assert smooth.mean() > 0.9
    np.testing.assert_allclose(G[smooth], fd[smooth], atol=1e-5)
    # on the zero level: the outward normal of the side
    cells = np.zeros((3, 3))
    cells[1, 1] = 100
    one = OccupancyGrid(cells, resolution=1.0)
    np.testing.assert_allclose(
        one.gradient([[1.0, 1.5], [2.0, 1.5], [1.5, 2.0]]), [[1.0, 0.0], [-1.0, 0.0], [0.0, -1.0]]
    )


def test_far_field_is_a_close_continuous_lower_bound():
    # a large open room: beyond WINDOW pixels from every wall, a lower bound within 1.62 px
    from evade.geometry.occupancy import WINDOW

    n = 2 * WINDOW + 60
    g = OccupancyGrid(np.zeros((n, n)), resolution=1.0)
    rng = np.random.default_rng(5)
    P = rng.uniform(0.0, n, size=(3000, 2))
    exact = -np.minimum(P, n - P).min(axis=1)
    d = g.signed_distance(P)
    near = exact > -WINDOW
    np.testing.assert_allclose(d[near], exact[near], atol=1e-9)
    assert (d >= exact - 1e-9).all() and (d <= exact + 1.62).all()
    Q = P + rng.normal(scale=0.05, size=P.shape)
    ratio = np.abs(g.signed_distance(Q) - d) / np.linalg.norm(Q - P, axis=1)
    assert ratio.max() <= np.sqrt(2) + 1e-9


def test_pickled_grid_drops_its_tables():
    g = World.from_map(MAPS / "depot.yaml").grid
    before = g.signed_distance([[5.0, 5.0]])
    assert "_tables" in g.__dict__
    h = pickle.loads(pickle.dumps(g))
    assert "_tables" not in h.__dict__ and h == g
    assert h.signed_distance([[5.0, 5.0]]) == before


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**16), name=st.sampled_from(["depot", "tb3-arena"]))
def test_short_runs_never_enter_a_blocked_or_unknown_pixel(seed, name):
    # the smallest field grids the pursuers' radii allow on each map
    cells = {"depot": 120, "tb3-arena": 120}[name]
    s = load_scenario(name).with_(field=dict(cells=cells), sim=dict(steps=30, seed=seed))
    r = simulate(s)
    g = s.world.grid
    pts = np.vstack([np.asarray(r.evader).reshape(-1, 2), np.asarray(r.pursuers).reshape(-1, 2)])
    i, j = g.cell_of(pts)
    assert (i >= 0).all()
    assert g.free[i, j].all()
    assert (g.signed_distance(pts) <= 0).all()
