"""The pipeline as Python functions: keyword arguments in, summaries out.

Each function runs one job of the ``potnav`` CLI (``field``, ``plan``, ``run``, ``sweep``,
``minima``, ``compare``, ``bench``, ``demo``, ``train``, ``evaluate``, ``arm``; ``compare --planners``
is :func:`compare_planners`, ``compare --worlds`` :func:`compare_worlds`, ``arm --cspace``
:func:`arm_cspace`) and returns its summary, a dict of plain values and NumPy arrays (what
``--json`` prints). The jobs live in :mod:`potnav.jobs`, one module per job; this module
is their one public face. Every job runs with JAX's persistent compilation cache on
(:func:`potnav.cache.enable_cache`: ``~/.cache/potnav/jax``, ``POTNAV_CACHE=off`` to turn it
off). With ``out_dir`` it also writes the job's files there, all of them
or none (see :class:`potnav.writers.Output`); without it, it only computes. Bad input raises
:class:`worlds.ParameterError` or :class:`worlds.WorldError` with a one-line message.

The numbers are the library's own objects: ``params`` a :class:`fields.FieldParams`,
``spec`` a :class:`fields.FieldSpec`, ``descent`` a :class:`navigation.DescentParams`,
``config`` a :class:`navigation.DescentConfig`, ``timing`` a :class:`Timing`. ``kind`` picks
the field (one of :data:`fields.KINDS`; ``None``: the additive field of ``params`` and
``spec``), with its own options ``kappa`` (navigation) and ``grid_resolution`` (harmonic and
wavefront, metres); ``params`` and ``spec`` belong to the additive kinds only.

>>> from potnav import pipeline
>>> s = pipeline.plan("open")
>>> s["status"], s["limits"]["within"]
('REACHED', True)
"""

import functools

from potnav.cache import enable_cache
from potnav.jobs import arm as _arm
from potnav.jobs import bench as _bench
from potnav.jobs import compare as _compare
from potnav.jobs import demo as _demo
from potnav.jobs import learn as _learn
from potnav.jobs import plan as _plan
from potnav.jobs import planners as _planners
from potnav.jobs.arm import ARM_CONFIG, ARM_DESCENT, ARM_EXAMPLES
from potnav.jobs.common import (
    MAX_SAMPLES,
    START_MARGIN,
    build_field,
    check_kind_options,
    load_world,
    random_starts,
    worlds_table,
)
from potnav.jobs.compare import COMPARE_CONFIG, COMPARE_DESCENT
from potnav.jobs.demo import DEMO_FIGURES
from potnav.jobs.learn import POLICY_OPTIONS
from potnav.jobs.plan import (
    FAILURES,
    STYLES,
    SWEEP_INFLUENCES,
    SWEEP_KAPPAS,
    SWEEP_STEP_SIZES,
    Timing,
)
from potnav.jobs.planners import JAX_PLANNERS, PLANNERS, RANDOM_WORLDS, TIME_BUDGET


def _cached(job):
    """``job``, run with the persistent compilation cache on (:mod:`potnav.cache`)."""

    @functools.wraps(job)
    def run(*args, **kwargs):
        enable_cache()
        return job(*args, **kwargs)

    return run


field = _cached(_plan.field)
plan = _cached(_plan.plan)
run = _cached(_plan.run)
sweep = _cached(_plan.sweep)
minima = _cached(_plan.minima)
compare = _cached(_compare.compare)
kappa_sweep = _cached(_compare.kappa_sweep)
compare_planners = _cached(_planners.compare_planners)
compare_worlds = _cached(_planners.compare_worlds)
bench = _cached(_bench.bench)
train = _cached(_learn.train)
evaluate = _cached(_learn.evaluate)
arm = _cached(_arm.arm)
arm_cspace = _cached(_arm.arm_cspace)
demo = _cached(_demo.demo)

__all__ = [
    # the jobs, in the order of the CLI's commands
    "worlds_table",
    "field",
    "plan",
    "run",
    "sweep",
    "minima",
    "compare",
    "kappa_sweep",
    "compare_planners",
    "compare_worlds",
    "bench",
    "train",
    "evaluate",
    "arm",
    "arm_cspace",
    "demo",
    # their settings and defaults
    "JOBS",
    "Timing",
    "load_world",
    "random_starts",
    "build_field",
    "check_kind_options",
    "MAX_SAMPLES",
    "START_MARGIN",
    "STYLES",
    "FAILURES",
    "SWEEP_STEP_SIZES",
    "SWEEP_INFLUENCES",
    "SWEEP_KAPPAS",
    "COMPARE_DESCENT",
    "COMPARE_CONFIG",
    "DEMO_FIGURES",
    "POLICY_OPTIONS",
    "PLANNERS",
    "JAX_PLANNERS",
    "TIME_BUDGET",
    "RANDOM_WORLDS",
    "ARM_EXAMPLES",
    "ARM_DESCENT",
    "ARM_CONFIG",
]

#: The names of the jobs, in the order of the CLI's commands.
JOBS = tuple(__all__[: __all__.index("JOBS")])
