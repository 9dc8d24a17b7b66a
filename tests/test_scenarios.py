"""Every built-in world does what its `expect` says, with the default parameters."""

from __future__ import annotations

import jax
import numpy as np
import pytest
import shapely

from potnav import fields, worlds
from potnav import navigation as nav
from potnav.navigation import DescentConfig, DescentParams, Status


def _descend(name, params=DescentParams(), config=DescentConfig(), key=None):
    w = worlds.load(name)
    return w, nav.descend(fields.Field(w), w.start, params, config, key)


def test_every_builtin_expectation_has_a_check():
    assert {worlds.load(n).expect for n in worlds.names()} <= set(CHECKS)


def check_reach(name):
    w, r = _descend(name)
    assert r.outcome == Status.REACHED, r.outcome
    assert np.linalg.norm(np.asarray(r.final_position) - w.goal) <= 0.05


def check_local_minimum(name):
    w, r = _descend(name)
    assert r.outcome == Status.LOCAL_MINIMUM, r.outcome
    end = np.asarray(r.final_position)
    assert np.linalg.norm(end - w.goal) > 1.0, "a local minimum away from the goal"
    if name == "u_trap":
        cup = w.obstacles[0].shape
        assert cup.convex_hull.contains(shapely.Point(end)) and not cup.contains(shapely.Point(end))
        # ... and the random-walk escape then reaches the goal.
        _, esc = _descend(
            name, config=DescentConfig(escapes=8, max_steps=20000), key=jax.random.key(0)
        )
        assert esc.outcome == Status.REACHED and int(esc.n_escapes) >= 1


def check_blocked_passage(name):
    w, r = _descend(name)
    assert r.outcome == Status.LOCAL_MINIMUM, r.outcome
    assert float(r.final_position[0]) < 4.8, "stopped before the gap"
    r = nav.descend(fields.Field(w, fields.FieldParams(rho0=0.25)), w.start)
    assert r.outcome == Status.REACHED, "passes when rho0 is below the half-gap"


def check_oscillation(name):
    w, r = _descend(name, DescentParams(step_size=0.2))
    assert r.outcome == Status.OSCILLATION and int(r.oscillation_period) >= 2, r.outcome
    w, r = _descend(name, DescentParams(step_size=0.01))
    assert r.outcome == Status.REACHED, r.outcome


def check_goal_unreachable(name):
    w = worlds.load(name)
    r = nav.descend(fields.Field(w), w.start)
    assert r.outcome == Status.LOCAL_MINIMUM
    assert np.linalg.norm(np.asarray(r.final_position) - w.goal) > 0.3, "stops short of the goal"
    r = nav.descend(fields.Field(w, spec=fields.FieldSpec(repulsive="gnron")), w.start)
    assert r.outcome == Status.REACHED


def check_saddle(name):
    w, r = _descend(name)
    assert r.outcome == Status.LOCAL_MINIMUM
    end = np.asarray(r.final_position)
    assert abs(end[1] - w.start[1]) < 1e-6, "stays on the symmetry axis"
    atlas = nav.find_minima(fields.Field(w), resolution=21)
    saddles = atlas.of_kind("saddle")
    assert saddles and min(np.linalg.norm(p.position - end) for p in saddles) < 0.05
    s = min(saddles, key=lambda p: np.linalg.norm(p.position - end))
    assert s.eigenvalues[0] < 0 < s.eigenvalues[1]
    assert s.gradient_norm <= 1e-3 * atlas.gradient_scale  # a critical point
    # A true saddle's basin is near zero: the starts on its stable manifold (the symmetry
    # axis) and no others, one row of the grid.
    k = next(i for i, p in enumerate(atlas.points) if p is s)
    x, y = atlas.grid
    rows, _ = np.nonzero(atlas.labels == k)
    assert np.all(np.abs(y[rows] - end[1]) < 1e-9) and s.basin_fraction < 2 / len(y)


def check_benchmark(name):
    w = worlds.load(name)
    assert len(w.obstacles) == 20
    r = nav.descend(fields.Field(w), w.start)
    assert r.outcome in set(Status) and float(r.min_clearance) > 0


CHECKS = {
    "reach": check_reach,
    "local_minimum": check_local_minimum,
    "blocked_passage": check_blocked_passage,
    "oscillation": check_oscillation,
    "goal_unreachable": check_goal_unreachable,
    "saddle": check_saddle,
    "benchmark": check_benchmark,
}


@pytest.mark.parametrize("name", worlds.names())
def test_builtin_world_behaves_as_its_expect_says(name):
    CHECKS[worlds.load(name).expect](name)
