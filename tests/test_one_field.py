"""One field class for the plane and for space: the same public calls give the same kinds of
answers in both dimensions, and the 3-D names are the one class's aliases."""

import numpy as np
import pytest

from evade import (
    Accuracy,
    Box,
    Circle,
    FieldBatch,
    FieldConfig,
    FieldSolution,
    HarmonicField,
    PoissonField,
    Rectangle,
    Sphere,
    World,
)
from evade.core.errors import EvadeError
from evade.fields.harmonic3d import HarmonicField3D
from evade.fields.poisson3d import FieldSolution3D, PoissonField3D

PLANE = World(boundary=Rectangle((0, 0), (10, 10)), obstacles=[Circle((6.5, 6.0), 1.0)])
SPACE = World(boundary=Box((0, 0, 0), (10, 10, 10)), obstacles=[Sphere((6.5, 6.0, 5.0), 1.0)])
CELLS = {2: 40, 3: 20}


def script(world: World) -> dict:
    """The same script of public calls for a planar and a 3-D world."""
    d = world.dim
    field = PoissonField(world, cells=CELLS[d])
    P0 = np.array([[2.0] * d, [2.0, 8.0] + [5.0] * (d - 2)])
    step = np.array([0.12] + [0.05] * (d - 1))
    me = np.array([[5.0] * d])
    out = {"field": field}
    sol = field.solve(P0, 1.0)
    sols = [sol]
    for k in range(1, 4):
        P = P0 + k * step
        st, *_ = field.assemble(P, 1.0)
        start = field.warm_start(sols[-1], st)
        assert start.shape == field.shape and np.all(np.isfinite(start))
        sol = field.solve(P, 1.0, x0=sols[-1], accuracy=Accuracy(), points=me)
        sols.append(sol)
    out["sols"] = sols
    out["P"] = P
    return out


@pytest.mark.parametrize("world", [PLANE, SPACE], ids=["plane", "space"])
def test_the_same_script_of_public_calls_runs_in_both_dimensions(world):
    d = world.dim
    run = script(world)
    field, sols, P = run["field"], run["sols"], run["P"]
    assert isinstance(field, PoissonField) and field.dim == d
    sol = sols[-1]
    assert isinstance(sol, FieldSolution) and sol.V.shape == field.shape
    assert sol.prior is not None and sol.iterations >= 1
    N = sol.equilibrium()
    assert N.shape == (d,) and bool(sol.inside([N])[0])
    assert sol.gradient([N]).shape == (1, d) and sol.value([N]).shape == (1,)
    assert sol.free.shape == field.shape and not np.any(sol.free & ~sol.active)
    E = sol.extended_values()
    assert np.all(np.isfinite(E[sol.active])) and np.allclose(E[sol.active], sol.V[sol.active])
    g = sol.grid
    assert g.V.shape == field.shape and (g.z is None) == (d == 2)
    frac = g.area_fraction
    assert np.all((frac > 0) == sol.active) and np.all(frac <= 1 + 1e-6)
    assert field.hierarchy is not None
    # the incremental system equals the one rebuilt from scratch, array by array
    st, b, m, pc = field.assemble(P, 1.0)
    st2, b2, m2, pc2 = field.assemble(P, 1.0, rebuild=True)
    for a, c in [(st.diag, st2.diag), (b, b2), (m, m2), *zip(st.faces, st2.faces, strict=True)]:
        np.testing.assert_allclose(a, c, rtol=1e-12, atol=1e-14)
    # the centres' level set: the same free centres (the box updates take the discs' φ only
    # within their boxes, where it can change a sign; the 3-D rebuild takes it everywhere)
    assert np.array_equal(pc < 0, pc2 < 0)
    A, rhs = field.system(P, 1.0)
    A2, rhs2 = field.system(P, 1.0, rebuild=True)
    assert A.shape == (np.prod(field.shape),) * 2 and abs(A - A2).max() < 1e-12
    np.testing.assert_allclose(rhs, rhs2, rtol=1e-12, atol=1e-14)
    # the accuracy rule's solve is close to the direct solve of the same system
    ref = field.solve(P, 1.0, method="direct")
    assert np.linalg.norm(ref.equilibrium() - N) < field.h


@pytest.mark.parametrize("world", [PLANE, SPACE], ids=["plane", "space"])
def test_replicas_shared_set_ups_and_batches_solve_as_a_fresh_field(world):
    d = world.dim
    config = FieldConfig(cells=CELLS[d])
    P = [[2.0] * d, [8.0, 2.0] + [5.0] * (d - 2)]
    fresh = PoissonField.from_config(world, config).solve(P, 1.0)
    a = PoissonField.shared(world, config)
    b = PoissonField.shared(world, config)
    assert a is not b and a.static is b.static and a.phi_nodes is b.phi_nodes
    if d == 2:  # the planar updates restore from the static system, shared
        assert a.static_workspace is b.static_workspace
    for f in (a, b, a.replica()):
        np.testing.assert_array_equal(f.solve(P, 1.0).V, fresh.V)
    # a replica of a field that has solved solves as a fresh field too
    moved = [[3.0] * d, [7.0, 3.0] + [5.0] * (d - 2)]
    ref = PoissonField.from_config(world, config).solve(moved, 1.0)
    np.testing.assert_array_equal(a.replica().solve(moved, 1.0).V, ref.V)
    batch = FieldBatch(PoissonField.from_config(world, config), size=2, threads=1)
    sols = batch.solve([P, P[:1]], radius=1.0)
    np.testing.assert_array_equal(sols[0].V, fresh.V)
    assert sols[1].equilibrium().shape == (d,)


@pytest.mark.parametrize("world", [PLANE, SPACE], ids=["plane", "space"])
def test_changed_boxes_are_the_cells_round_the_discs_now_and_before(world):
    d = world.dim
    field = PoissonField(world, cells=CELLS[d])
    field.solve([[2.0] * d], 1.0)
    assert field.changed_boxes() == []
    field.assemble([[2.5] * d], 1.0)
    boxes = field.changed_boxes()
    assert boxes and all(len(b) == d for b in boxes)
    # every cell whose row changed lies in one of the boxes
    before = PoissonField(world, cells=CELLS[d]).assemble([[2.0] * d], 1.0)
    after = field.assemble([[2.5] * d], 1.0)
    changed = before[0].diag != after[0].diag
    inside = np.zeros(field.shape, dtype=bool)
    for box in field.changed_boxes():
        inside[box] = True
    assert np.any(changed) and not np.any(changed & ~inside)


@pytest.mark.parametrize("world", [PLANE, SPACE], ids=["plane", "space"])
def test_one_radius_per_disc_in_both_dimensions(world):
    d = world.dim
    field = PoissonField(world, cells=CELLS[d])
    P = np.array([[2.0] * d, [8.0, 2.0] + [5.0] * (d - 2)])
    common = field.system(P, 1.0, rebuild=True)
    each = field.system(P, np.array([1.0, 1.0]), rebuild=True)
    assert abs(common[0] - each[0]).max() == 0 and np.array_equal(common[1], each[1])
    mixed = field.system(P, np.array([1.0, 1.6]))
    ref = field.system(P, np.array([1.0, 1.6]), rebuild=True)
    assert abs(mixed[0] - ref[0]).max() < 1e-12
    np.testing.assert_allclose(mixed[1], ref[1], rtol=1e-12, atol=1e-14)
    # the larger disc takes more free measure away than the common radius does
    _, _, m_common, _ = field.assemble(P, 1.0, rebuild=True)
    _, _, m_mixed, _ = field.assemble(P, np.array([1.0, 1.6]), rebuild=True)
    assert m_mixed.sum() < m_common.sum()
    with pytest.raises(EvadeError, match=r"pursuers\.radius"):
        field.solve(P, np.array([1.0, 1.0, 1.0]))


def test_the_three_d_names_are_the_one_class():
    assert PoissonField3D is PoissonField and FieldSolution3D is FieldSolution
    assert HarmonicField3D is HarmonicField
    field = PoissonField(SPACE, cells=12)
    assert isinstance(field, PoissonField) and isinstance(field.solve(), FieldSolution)
    hf = HarmonicField(SPACE, cells=12)
    assert isinstance(hf, HarmonicField) and hf.dim == 3
    assert PoissonField(SPACE).cells == 32 and PoissonField(PLANE).cells == 128


@pytest.mark.parametrize("world", [PLANE, SPACE], ids=["plane", "space"])
def test_pursuers_of_the_wrong_dimension_are_refused_naming_the_field(world):
    field = PoissonField(world, cells=CELLS[world.dim])
    with pytest.raises(EvadeError, match=rf"pursuers: expected an \(L, {world.dim}\) array"):
        field.solve([[1.0, 2.0, 3.0, 4.0, 5.0]], 1.0)
    with pytest.raises(EvadeError, match="pursuers: positions must be finite"):
        field.solve([[np.nan] * world.dim], 1.0)
