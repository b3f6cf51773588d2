"""PoissonField.shared: the static set-up shared, the solves those of a fresh field."""

from __future__ import annotations

import numpy as np

from evade import PoissonField, load_scenario


def test_a_shared_field_solves_as_a_fresh_one_step_for_step():
    s = load_scenario("two-in-clutter").with_(field=dict(cells=64))
    a = PoissonField.shared(s.world, s.field)
    b = PoissonField.shared(s.world, s.field)  # a second replica of the same set-up
    c = PoissonField.from_config(s.world, s.field)
    assert a.static is b.static and a.static is not c.static
    rng = np.random.default_rng(0)
    P = np.array([[2.0, 8.0], [8.5, 2.5]])
    prev = {id(f): None for f in (a, b, c)}
    for _ in range(6):
        P = P + rng.normal(scale=0.05, size=P.shape)
        sols = []
        for f in (a, b, c):
            sol = f.solve(pursuers=P, radius=0.3, x0=prev[id(f)], tol=1e-10)
            prev[id(f)] = sol
            sols.append(sol)
        np.testing.assert_array_equal(sols[0].V, sols[2].V)
        np.testing.assert_array_equal(sols[1].V, sols[2].V)


def test_the_cache_keeps_the_last_few_set_ups():
    from evade.fields.poisson import SHARED_CACHE

    scen = [load_scenario("open-square").with_(field=dict(cells=40 + 4 * k)) for k in range(6)]
    first = PoissonField.shared(scen[0].world, scen[0].field)
    assert PoissonField.shared(scen[0].world, scen[0].field).static is first.static
    for s in scen[1 : SHARED_CACHE + 1]:
        PoissonField.shared(s.world, s.field)
    # pushed out by SHARED_CACHE newer set-ups: built again
    assert PoissonField.shared(scen[0].world, scen[0].field).static is not first.static
