"""Sampling-based baselines from OMPL (the ``ompl`` package, 2.x): RRT, RRT-Connect, RRT* and
PRM in the world's free space, for the point robot of the world's radius.

A state is valid where the exact clearance (``fields``: signed distance minus the robot
radius) is positive; a motion is valid where the exact segment clearance is
(:func:`fields.distance.segment_clearance`, through OMPL's motion validator, so that no
motion tunnels through a thin wall between checked states). The planners get a fixed time
budget and OMPL's random generator a seed. A plan succeeds only with OMPL's *exact*
solution: an approximate one (the nearest the tree came to the goal) is reported as a
failure, without a path. Solutions are optionally shortened by OMPL's own
``PathSimplifier`` (``simplifyMax``), which keeps them valid under the same checks.

Budgets: ``time_budget`` seconds, and optionally ``iterations``: the planner stops after
that many of its iterations (counted by OMPL's termination condition, which the planners
ask once per iteration) or when the time is up, whichever comes first. With an iteration
budget and a time budget generous enough never to bind, RRT, RRT-Connect and RRT* do the
same work on any machine, so a seed gives the same path run after run, however loaded the
machine. (RRT and RRT-Connect stop at their first solution even without one.) PRM grows
its roadmap on a thread of its own while the caller's thread looks for a solution, so its
result depends on the machine's speed, and it takes no iteration budget (a Python
termination condition asked from both threads deadlocks OMPL's bindings): it is refused.

Without an importable ``ompl`` (a platform it has no wheel for) the rest of potnav works;
:func:`available` says so and :func:`plan` raises :class:`OmplMissing`.
"""

from __future__ import annotations

import functools
import time
from typing import Any, NamedTuple

import numpy as np

from potnav.worlds.checks import ParameterError, boolean, integer, one_of, positive

__all__ = ["PLANNERS", "SamplingResult", "OmplMissing", "available", "plan"]

#: The OMPL planners, by the names the comparison uses.
PLANNERS = ("rrt", "rrt_connect", "rrt_star", "prm")
_CLASSES = {"rrt": "RRT", "rrt_connect": "RRTConnect", "rrt_star": "RRTstar", "prm": "PRM"}
#: The largest iteration budget.
MAX_ITERATIONS = 10**9


class OmplMissing(ImportError):
    """The ``ompl`` package cannot be imported here."""


@functools.lru_cache(maxsize=1)
def _ompl():
    try:
        from ompl import base, geometric, util
    except ImportError as e:  # pragma: no cover - ompl is a dependency here
        raise OmplMissing(
            f"the sampling baselines need the 'ompl' package (pip install ompl), "
            f"which cannot be imported: {e}"
        ) from None
    util.setLogLevel(util.LOG_NONE)
    return base, geometric, util


def available() -> bool:
    """Whether OMPL can be imported."""
    try:
        _ompl()
        return True
    except OmplMissing:
        return False


class SamplingResult(NamedTuple):
    """One OMPL plan.

    Attributes:
      planner: one of :data:`PLANNERS`.
      solved: OMPL found an exact solution (within ``goal_tolerance`` of the goal).
      status: OMPL's status in words (e.g. ``"Exact solution"``, ``"Approximate solution"``).
      path: ``[M, 2]`` from start to goal, or ``None`` when not solved.
      path_length: metres (NaN when not solved).
      min_clearance: the least clearance of the path's segments, exact (NaN when not solved).
      planning_time: seconds spent in OMPL's ``solve`` (and simplification).
      seed: the seed of OMPL's random generator.
    """

    planner: str
    solved: bool
    status: str
    path: Any
    path_length: float
    min_clearance: float
    planning_time: float
    seed: int


@functools.lru_cache(maxsize=1)
def _validator_class():
    from potnav.fields.distance import segment_clearance_jit

    base = _ompl()[0]

    class ExactSegments(base.MotionValidator):
        """OMPL's motion check by the exact segment clearance. It holds no reference to
        its ``SpaceInformation`` (which holds it): a cycle through C++ would never be
        collected."""

        def __init__(self, si, world):
            super().__init__(si)
            self.world = world

        def checkMotion(self, s1, s2):  # noqa: N802 (OMPL's name)
            return bool(segment_clearance_jit(s1[0], s1[1], s2[0], s2[1], self.world) > 0)

    return ExactSegments


def plan(
    world,
    start=None,
    goal=None,
    *,
    planner: str = "rrt_connect",
    time_budget: float = 1.0,
    iterations: int | None = None,
    seed: int = 0,
    simplify: bool = True,
    goal_tolerance: float = 0.05,
    planner_range: float | None = None,
) -> SamplingResult:
    """A plan by OMPL's ``planner`` from ``start`` to ``goal`` (default: the world's).

    Args:
      world: a :class:`worlds.World`, a name or a path (a field: its world).
      planner: one of :data:`PLANNERS`.
      time_budget: seconds OMPL may spend (positive).
      iterations: the most planner iterations (``None``: the time budget alone; not for
        ``prm``); see the module docstring.
      seed: OMPL's random seed.
      simplify: shorten the solution with OMPL's path simplifier.
      goal_tolerance: metres from the goal that count as arrived.
      planner_range: the tree planners' extension length, metres (default: OMPL's, a
        fifth of the space's extent).

    Raises:
      ParameterError: an unknown planner, a non-positive budget, a start or goal in
        collision.
      OmplMissing: without the ``ompl`` package.
    """
    one_of("ompl plan", "planner", planner, PLANNERS)
    budget = positive("ompl plan", "time_budget", time_budget)
    if iterations is not None:
        iterations = integer("ompl plan", "iterations", iterations, 1, MAX_ITERATIONS)
        if planner == "prm":
            raise ParameterError(
                "ompl plan: prm takes no iteration budget (it grows its roadmap "
                "on a thread of its own); give it a time_budget alone"
            )
    seed = integer("ompl plan", "seed", seed, 0, 2**31 - 1)
    simplify = boolean("ompl plan", "simplify", simplify)
    tol = positive("ompl plan", "goal_tolerance", goal_tolerance)
    if planner_range is not None:
        planner_range = positive("ompl plan", "planner_range", planner_range)
    import jax.numpy as jnp

    from potnav.fields.distance import segment_clearance_jit
    from potnav.navigation.planning.trajopt import compiled_world

    base, geometric, util = _ompl()
    cw = compiled_world(world)
    start, goal = _ends(cw, start, goal)
    util.RNG.setSeed(seed)
    si, setup, held = _problem(base, geometric, cw, start, goal, tol, planner, planner_range)
    t0 = time.perf_counter()
    status = _solve(base, setup, budget, iterations)
    exact = status == base.PlannerStatus.EXACT_SOLUTION and setup.haveSolutionPath()
    if exact and not setup.haveExactSolutionPath():  # PRM may call a reached goal approximate
        exact = False
    path = None
    if exact:
        sol = geometric.PathGeometric(setup.getSolutionPath())
        if simplify:
            geometric.PathSimplifier(si).simplifyMax(sol)
        path = np.array([[s[0], s[1]] for s in sol.getStates()], float)  # copy now
    elapsed = time.perf_counter() - t0
    del held  # (OMPL is done with them)
    if path is None:
        return SamplingResult(
            planner, False, status.asString(), None, float("nan"), float("nan"), elapsed, seed
        )
    seg = segment_clearance_jit(
        jnp.asarray(path[:-1, 0]),
        jnp.asarray(path[:-1, 1]),
        jnp.asarray(path[1:, 0]),
        jnp.asarray(path[1:, 1]),
        cw,
    )
    return SamplingResult(
        planner,
        True,
        status.asString(),
        path,
        float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))),
        float(np.min(np.asarray(seg))),
        elapsed,
        seed,
    )


def _ends(cw, start, goal):
    """The start and goal (the world's by default), each two finite numbers in free space;
    the motion check compiled on them (not inside OMPL's time budget)."""
    from potnav.fields.distance import clearance_jit, segment_clearance_jit

    if start is None or goal is None:
        start = np.asarray(cw.start) if start is None else start
        goal = np.asarray(cw.goal) if goal is None else goal
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    for name, p in (("start", start), ("goal", goal)):
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise ParameterError(f"ompl plan: {name} must be two finite numbers, got {p.tolist()}")
        c = float(clearance_jit(p[0], p[1], cw))
        if c <= 0:
            raise ParameterError(
                f"ompl plan: the {name} {tuple(np.round(p, 6))} is in collision "
                f"(clearance {c:.3g} m)"
            )
    # Compile the motion check now, not inside OMPL's time budget.
    segment_clearance_jit(float(start[0]), float(start[1]), float(goal[0]), float(goal[1]), cw)
    return start, goal


def _problem(base, geometric, cw, start, goal, tol, planner, planner_range):
    """OMPL's space (the bounds, or the disk's box), validity and motion checks, start and
    goal, and the planner: ``(space information, simple setup, the Python objects OMPL
    holds)``; the caller keeps the last alive while OMPL runs (OMPL's own pointers do not)."""
    from potnav.fields.distance import clearance_jit

    xmin, ymin, xmax, ymax = (float(v) for v in np.asarray(cw.bounds))
    if bool(cw.is_disk):
        cx, cy, r = (float(v) for v in np.asarray(cw.disk))
        xmin, ymin, xmax, ymax = cx - r, cy - r, cx + r, cy + r
    space = base.RealVectorStateSpace(2)
    bounds = base.RealVectorBounds(2)
    bounds.setLow(0, xmin)
    bounds.setLow(1, ymin)
    bounds.setHigh(0, xmax)
    bounds.setHigh(1, ymax)
    space.setBounds(bounds)
    si = base.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: bool(clearance_jit(s[0], s[1], cw) > 0))
    validator = _validator_class()(si, cw)
    si.setMotionValidator(validator)
    si.setup()
    setup = geometric.SimpleSetup(si)
    a, b = si.allocState(), si.allocState()
    a[0], a[1] = float(start[0]), float(start[1])
    b[0], b[1] = float(goal[0]), float(goal[1])
    setup.setStartAndGoalStates(a, b, tol)
    p = getattr(geometric, _CLASSES[planner])(si)
    if planner_range is not None and hasattr(p, "setRange"):
        p.setRange(planner_range)
    setup.setPlanner(p)
    setup.setup()
    return si, setup, (space, bounds, validator, p, a, b)


def _solve(base, setup, budget, iterations):
    """OMPL's solve within ``budget`` seconds (and ``iterations``, if given)."""
    if iterations is None:
        status = setup.solve(budget)
    else:
        asked = [0]

        def spent():  # OMPL asks once per planner iteration
            asked[0] += 1
            return asked[0] > iterations

        status = setup.solve(
            base.plannerOrTerminationCondition(
                base.PlannerTerminationCondition(spent),
                base.timedPlannerTerminationCondition(budget),
            )
        )
    return status
