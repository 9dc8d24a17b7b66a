"""Planners (JAX): gradient descent, diagnostics, sweeps, the minima atlas (batches sharded
across devices and processes, sweeps checkpointed); beside them CHOMP and the notes'
constrained optimisation, and OMPL's sampling planners (:mod:`navigation.planning.sampling`).

Names load from their modules on first use; the descent's types
(:mod:`navigation.planning.descent_types`) load no JAX."""

from potnav.worlds.lazy import lazy_names

__getattr__, __dir__, __all__ = lazy_names(
    __name__,
    {
        "descent_types": (
            "METHODS",
            "BatchResult",
            "DescentConfig",
            "DescentParams",
            "DescentResult",
            "Status",
        ),
        "descent": ("descend", "descend_batch"),
        "checkpoint": ("CheckpointWarning",),
        "devices": ("local_devices",),
        "minima": (
            "CRITICAL_KINDS",
            "STALL_RELATIVE",
            "CriticalPoint",
            "MinimaAtlas",
            "find_minima",
        ),
        "notes": ("NotesResult", "notes_optimise"),
        "sweeps": ("SweepResult", "chunk_members", "sweep"),
        "trajopt": (
            "ChompConfig",
            "ChompParams",
            "ChompResult",
            "OptStatus",
            "chomp",
            "resample",
            "straight_line",
        ),
        "sampling": (),
    },
    globals(),
)
__all__ += ["sampling"]
