"""The pipeline as Python functions: keyword arguments in, summaries out.

Each function runs one job of the ``potnav`` CLI (``field``, ``plan``, ``run``, ``sweep``,
``minima``, ``compare``, ``demo``, ``train``, ``evaluate``, ``arm``; ``compare --planners``
is :func:`compare_planners`, ``compare --worlds`` :func:`compare_worlds`, ``arm --cspace``
:func:`arm_cspace`) and returns its summary, a dict of plain values and NumPy arrays (what
``--json`` prints). The jobs live in :mod:`potnav.jobs`, one module per job; this module
is their one public face. With ``out_dir`` it also writes the job's files there, all of them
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

from potnav.jobs.arm import ARM_CONFIG, ARM_DESCENT, ARM_EXAMPLES, arm, arm_cspace
from potnav.jobs.common import (
    MAX_SAMPLES,
    START_MARGIN,
    build_field,
    load_world,
    random_starts,
    worlds_table,
)
from potnav.jobs.compare import COMPARE_CONFIG, COMPARE_DESCENT, compare, kappa_sweep
from potnav.jobs.demo import DEMO_FIGURES, demo
from potnav.jobs.learn import POLICY_OPTIONS, evaluate, train
from potnav.jobs.plan import (
    FAILURES,
    STYLES,
    SWEEP_INFLUENCES,
    SWEEP_KAPPAS,
    SWEEP_STEP_SIZES,
    Timing,
    field,
    minima,
    plan,
    run,
    sweep,
)
from potnav.jobs.planners import (
    JAX_PLANNERS,
    PLANNERS,
    RANDOM_WORLDS,
    TIME_BUDGET,
    compare_planners,
    compare_worlds,
)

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
