"""navigation.sweep and navigation.find_minima."""

from __future__ import annotations

import re

import numpy as np
import pytest

from potnav import fields
from potnav import navigation as nav
from potnav.navigation import DescentConfig, DescentParams, Status


@pytest.fixture(scope="module")
def gap():
    return fields.Field("narrow_gap")


def test_sweep_equals_the_flat_batch_and_is_independent_of_chunking(gap):
    starts = np.array([[1.5, 5.0], [2.0, 3.0], [1.0, 7.0]])
    steps, rho0 = [0.005, 0.02, 0.1], [0.2, 0.5, 1.0, 1.5]
    calls = []
    a = nav.sweep(
        gap, starts, steps, rho0, chunk_size=8, progress=lambda d, t: calls.append((d, t))
    )
    b = nav.sweep(gap, starts, steps, rho0, chunk_size=1000)
    assert a.status.shape == (3, 4, 3) and a.success_rate.shape == (3, 4)
    for k in ("status", "n_steps", "path_length", "min_clearance"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    # Progress: after every chunk, increasing, ending at the total.
    assert calls[-1] == (36, 36) and [d for d, _ in calls] == sorted({d for d, _ in calls})
    assert len(calls) == 5
    # Cell (s, i), start n is exactly the descent with those parameters.
    for s, i, n in [(0, 0, 0), (1, 3, 2), (2, 1, 1)]:
        f = fields.Field(gap.world, gap.params._replace(rho0=rho0[i]), gap.spec)
        r = nav.descend(
            f, starts[n], DescentParams(step_size=steps[s]), DescentConfig(record_path=False)
        )
        assert int(r.status) == a.status[s, i, n] and int(r.n_steps) == a.n_steps[s, i, n]
        assert float(r.path_length) == a.path_length[s, i, n]


def test_sweep_statistics(gap):
    r = nav.sweep(gap, [[1.5, 5.0], [1.5, 5.2]], [0.01], [0.2, 1.0])
    np.testing.assert_array_equal(r.success_rate, [[1.0, 0.0]])
    np.testing.assert_array_equal(r.share(Status.LOCAL_MINIMUM), [[0.0, 1.0]])
    # 7 m from start to goal, less the goal tolerance, a little more for the start off axis.
    assert np.isnan(r.mean_path_length[0, 1]) and 6.9 < r.mean_path_length[0, 0] < 7.2
    total = sum(r.share(s) for s in Status)
    np.testing.assert_allclose(total, 1.0)
    np.testing.assert_allclose(r.mean_steps, r.n_steps.mean(-1))


@pytest.mark.slow  # chunking is also checked by the test above
def test_sweep_memory_is_bounded_by_chunks(gap):
    """A sweep larger than its memory budget runs in chunks (the smallest is 256 members, and
    400 are cut into two equal chunks of 200, which waste least), with the same results as
    one big call."""
    starts = np.tile([[1.5, 5.0]], (100, 1)) + np.linspace(0, 0.5, 100)[:, None] * [0, 1]
    calls = []
    small = nav.sweep(
        gap, starts, [0.01, 0.05], [0.3, 1.0], budget_bytes=1, progress=lambda d, t: calls.append(d)
    )
    assert calls == [200, 400]
    big = nav.sweep(gap, starts, [0.01, 0.05], [0.3, 1.0])
    assert np.array_equal(small.status, big.status)
    # The budget is honoured: 2 GiB holds the largest chunk, paths kept or not.
    for cfg in (DescentConfig(record_path=False), DescentConfig(record_path=True, max_steps=5000)):
        n = nav.chunk_members(cfg, budget_bytes=2 << 30)
        assert 256 <= n <= 65536


@pytest.mark.parametrize(
    "kw,words",
    [
        (dict(step_sizes=[0.0, 0.1]), "sweep.step_sizes must be positive and finite"),
        (dict(step_sizes=[]), "sweep.step_sizes must be positive and finite, got []"),
        (dict(values=[np.nan]), "sweep.values must be positive and finite"),
        (dict(values=[0.005]), "sweep.values must be above rho_min = 0.01 m"),
    ],
)
def test_bad_sweep_input_is_refused(gap, kw, words):
    args = dict(starts=[[1.5, 5.0]], step_sizes=[0.01], values=[1.0]) | kw
    with pytest.raises(ValueError, match=re.escape(words)):
        nav.sweep(gap, **args)


def test_minima_atlas_of_u_trap():
    atlas = nav.find_minima(fields.Field("u_trap"), resolution=31)
    kinds = [p.kind for p in atlas.points]
    assert kinds.count("goal") == 1 and kinds.count("local_minimum") == 1
    trap = atlas.of_kind("local_minimum")[0]
    np.testing.assert_allclose(trap.position, [4.71, 5.0], atol=0.01)
    assert np.all(trap.eigenvalues > 0)
    goal = atlas.of_kind("goal")[0]
    np.testing.assert_allclose(goal.position, [8.5, 5.0], atol=1e-3)
    np.testing.assert_allclose(goal.eigenvalues, [1.0, 1.0], rtol=1e-3)  # zeta I
    assert atlas.labels.shape == (31, 31) and atlas.status.shape == (31, 31)
    # Basins: every free start that came to rest has a label; fractions add up.
    assert sum(p.basin_fraction for p in atlas.points) <= 1.0 + 1e-9
    assert sum(p.n_starts for p in atlas.points) == int((atlas.labels >= 0).sum())
    assert np.all(atlas.labels[~atlas.free] == -1)
    # Starts in front of the cup's mouth end in the trap; starts behind the goal reach it.
    x, y = atlas.grid
    ix = lambda v, axis: int(np.argmin(np.abs(axis - v)))  # noqa: E731
    label = lambda p: next(i for i, q in enumerate(atlas.points) if q is p)  # noqa: E731
    assert atlas.labels[ix(5.0, y), ix(2.0, x)] == label(trap)
    assert atlas.labels[ix(5.0, y), ix(9.5, x)] == label(goal)


def test_find_minima_refuses_bad_input():
    with pytest.raises(ValueError, match="resolution must be an integer >= 3"):
        nav.find_minima(fields.Field("open"), resolution=2)
    with pytest.raises(ValueError, match="escapes must be 0"):
        nav.find_minima(fields.Field("open"), config=DescentConfig(escapes=2))
