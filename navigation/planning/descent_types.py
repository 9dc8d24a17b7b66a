"""The descent's public types: the outcome labels, the step's numbers, the run's settings
and the results (see :mod:`navigation.planning.descent` for the method). No JAX is loaded
here."""

from __future__ import annotations

import dataclasses
import enum
from typing import Any, NamedTuple

import numpy as np

from potnav.fields.params import check_representable, is_traced
from potnav.worlds.checks import boolean, fail, integer, interval, one_of, positive

__all__ = [
    "Status",
    "DescentParams",
    "DescentConfig",
    "DescentShape",
    "DescentLimits",
    "DescentResult",
    "BatchResult",
    "METHODS",
    "RUNNING",
    "EMPTY",
    "DEFAULT_SLOTS",
    "REFILL_EVERY",
    "DIVERGENCE_FACTOR",
]

METHODS = ("fixed", "normalised", "armijo", "momentum")
RUNNING = -1
EMPTY = -2  # a work-queue slot with no member
#: Members stepped together by default. Fewer slots waste less on a finished batch's tail;
#: more amortise each step's fixed cost. 1024 is the best of 1024..16384 on `cluttered`.
DEFAULT_SLOTS = 1024
#: Steps between two refills of the work queue.
REFILL_EVERY = 8
#: How far beyond its start (as a multiple of the start's distance to the goal) an iterate
#: may go before the run counts as diverged.
DIVERGENCE_FACTOR = 1.0e3


class Status(enum.IntEnum):
    """How a descent ended (see :mod:`navigation.planning.descent`). ``CUT_OFF``: the field
    has no way from the start to the goal (a grid field whose grid does not join the
    start's region to the goal, at its resolution), so the descent did not start."""

    REACHED = 0
    LOCAL_MINIMUM = 1
    OSCILLATION = 2
    COLLISION = 3
    MAX_STEPS = 4
    DIVERGED = 5
    CUT_OFF = 6


class DescentParams(NamedTuple):
    """The numbers of a descent, all traced (scalars, or one value per batch member).

    Attributes:
      step_size: gamma (for ``normalised``: the step length in metres).
      goal_tolerance: distance to the goal that counts as reached, metres.
      gradient_tolerance: gradient norm below which the robot is at a critical point.
      stall_tolerance: metres travelled over a window below which the robot is stuck.
      momentum: mu of the heavy-ball method, in [0, 1).
      armijo_c: sufficient-decrease constant c1 of the line search, in (0, 1).
      armijo_shrink: backtracking factor of the line search, in (0, 1).
      safety: fraction of the clearance a safeguarded step may use, in (0, 1).
      walk_step: standard deviation of a random-walk step of an escape, metres.
    """

    step_size: Any = 0.01
    goal_tolerance: Any = 0.05
    gradient_tolerance: Any = 1e-3
    stall_tolerance: Any = 1e-3
    momentum: Any = 0.9
    armijo_c: Any = 1e-4
    armijo_shrink: Any = 0.5
    safety: Any = 0.5
    walk_step: Any = 0.3

    def validate(self, dtype=None) -> DescentParams:
        """Raises ``ValueError`` naming the first parameter out of its range, or that
        ``dtype`` (the compute dtype, default JAX's float) cannot hold."""
        unit = {"momentum": "[)", "armijo_c": "()", "armijo_shrink": "()", "safety": "()"}
        for name, v in self._asdict().items():
            if is_traced(v):
                continue
            if name in unit:
                a = interval("DescentParams", name, v, 0.0, 1.0, closed=unit[name], array=True)
            else:
                a = positive("DescentParams", name, v, array=True)
            check_representable("DescentParams", name, a, dtype, zero=name == "momentum")
        return self


@dataclasses.dataclass(frozen=True)
class DescentShape:
    """What of a :class:`DescentConfig` shapes the compiled program (static): the method,
    the safeguard, whether escapes are made and how many escape points are kept, and
    whether paths are kept. Two configs of one shape share one program."""

    method: str
    safeguard: bool
    escapes: int
    record_path: bool


class DescentLimits(NamedTuple):
    """The counts of a :class:`DescentConfig` that only enter arithmetic and loop
    conditions: traced ``int32`` scalars, so that changing them compiles nothing."""

    max_steps: Any
    window: Any
    walk_steps: Any
    max_backtracks: Any


@dataclasses.dataclass(frozen=True)
class DescentConfig:
    """The settings of a descent: its :class:`DescentShape` (static: changing the method,
    the safeguard, the escape count or path keeping compiles a new program) and its
    :class:`DescentLimits` (traced: step counts, windows, walks and backtracks change no
    program; see :meth:`split`).

    Attributes:
      method: one of ``fixed``, ``normalised``, ``armijo``, ``momentum``.
      max_steps: the most steps a member takes.
      window: steps over which stalls and oscillations are judged.
      safeguard: cap every step by the clearance (no collision is then possible).
      escapes: how many random-walk escapes from local minima (0: none).
      walk_steps: length of the first random walk, in steps (doubling at each escape).
      max_backtracks: the most halvings of one Armijo line search.
      record_path: keep every position (off in sweeps, which need only the outcome).
    """

    method: str = "fixed"
    max_steps: int = 1000
    window: int = 32
    safeguard: bool = True
    escapes: int = 0
    walk_steps: int = 100
    max_backtracks: int = 20
    record_path: bool = True

    def __post_init__(self):
        one_of("DescentConfig", "method", self.method, METHODS)
        for name, low in (
            ("max_steps", 1),
            ("window", 4),
            ("escapes", 0),
            ("walk_steps", 1),
            ("max_backtracks", 1),
        ):  # (the counters are int32)
            integer("DescentConfig", name, getattr(self, name), low, 2**31 - 2)
        for name in ("safeguard", "record_path"):
            boolean("DescentConfig", name, getattr(self, name))
        if self.escapes >= 31 or self.walk_steps * 2**self.escapes >= 2**31 - 1:
            fail(
                "DescentConfig",
                "escapes",
                f"such that the last random walk, walk_steps * "
                f"2**escapes = {self.walk_steps} * 2**escapes steps, stays below 2**31 - 1",
                self.escapes,
            )

    def split(self) -> tuple[DescentShape, DescentLimits]:
        """The static shape and the traced limits (``int32`` arrays) of this config."""
        shape = DescentShape(self.method, self.safeguard, self.escapes, self.record_path)
        limits = DescentLimits(
            *(
                np.asarray(getattr(self, f), np.int32)
                for f in ("max_steps", "window", "walk_steps", "max_backtracks")
            )
        )
        return shape, limits


class DescentResult(NamedTuple):
    """One descent. Positions in metres; ``path`` is padded with the final position.

    Attributes:
      path: ``[max_steps + 1, 2]``, or, when ``max_steps`` is long, fewer rows that still
        hold every step taken (``[1, 2]``, the final position, if paths are not kept).
        Rows past ``n_steps`` repeat the final position.
      n_steps: steps taken.
      status: a :class:`Status` value.
      path_length: metres travelled.
      min_clearance: the least clearance along the path, metres: exact over every point
        and every straight segment between two (``fields.distance.segment_clearance``); in
        a world with a near-obstacle grid (:mod:`fields.near`: large worlds), exact where
        it is below the grid's reach less its step and the robot radius (the field's
        ``rho0``, for the grid a field builds), and between that level and the exact value
        beyond it (a path that comes no nearer to anything); in the field's own units for a field
        whose points are not a world's (an arm's C-space: radians, a lower bound).
      final_gradient_norm: the gradient norm at the final position.
      final_position: ``[2]``.
      final_potential: the potential at the final position.
      oscillation_period: period in steps of a detected oscillation, else 0.
      n_escapes: random-walk escapes made.
      escape_points: ``[max(escapes, 1), 2]``, where each escape started (zeros beyond
        ``n_escapes``).
    """

    path: Any
    n_steps: Any
    status: Any
    path_length: Any
    min_clearance: Any
    final_gradient_norm: Any
    final_position: Any
    final_potential: Any
    oscillation_period: Any
    n_escapes: Any
    escape_points: Any

    @property
    def outcome(self) -> Status:
        return Status(int(self.status))


class BatchResult(DescentResult):
    """:class:`DescentResult` with a leading batch axis on every field."""

    def __getitem__(self, i):
        if isinstance(i, (int, np.integer)):
            return DescentResult(*(np.asarray(f)[i] for f in self))
        return super().__getitem__(i)
