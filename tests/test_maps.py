"""Occupancy-grid worlds: ROS map_server / nav2 maps read as map_server reads them."""

import pickle
import tomllib

import numpy as np
import pytest
import yaml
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
    assert w.bounds == pytest.approx((x0, y0, x0 + cols * h, y0 + rows * h))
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
        ("[5.0, 2.0]", "evader.start: (5, 2) is outside the boundary"),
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
