"""How much memory a call may plan to use, and the one-line refusal when it needs more.

Array sizes in potnav follow from user input (``max_steps``, grid resolutions, numbers of
starts and samples), so every call that allocates by them estimates the bytes first and
refuses what cannot fit, naming the input, instead of failing inside XLA or the allocator.
"""

from __future__ import annotations

import os

from potnav.worlds.checks import ParameterError

__all__ = ["memory_budget", "check_memory", "format_bytes"]


def memory_budget() -> int:
    """Bytes one call may plan to use: half of the machine's physical memory (or the value
    of the ``POTNAV_MEMORY_BUDGET`` environment variable, in bytes, when it is set)."""
    env = os.environ.get("POTNAV_MEMORY_BUDGET")
    if env:
        try:
            return max(1, int(float(env)))
        except (ValueError, OverflowError):
            raise ParameterError(
                f"POTNAV_MEMORY_BUDGET must be a number of bytes, got {env!r}"
            ) from None
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2
    except (ValueError, OSError, AttributeError):  # not a POSIX system: a modest default
        return 4 << 30


def format_bytes(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def check_memory(nbytes: float, what: str) -> None:
    """Raises ``ValueError`` when ``nbytes`` exceed :func:`memory_budget`; ``what`` says in
    words what needs them and which inputs set the size (e.g. ``"descend_batch: the paths
    of 16 descents of up to max_steps = 10000000 steps"``)."""
    budget = memory_budget()
    if nbytes > budget:
        why = (
            "POTNAV_MEMORY_BUDGET"
            if os.environ.get("POTNAV_MEMORY_BUDGET")
            else "half of this machine's memory"
        )
        raise ParameterError(
            f"{what} need {format_bytes(nbytes)}, more than the "
            f"{format_bytes(budget)} one call may use ({why}); ask for less"
        )
