"""Canonical sizes: every array size that a compiled program depends on (members, slots,
kept path rows, a compiled world's polygons, edges and circles, grid resolutions) is
rounded up to a bucket, so that nearby sizes share one program.

The buckets are the powers of two and their three-quarters, 1, 2, 3, 4, 6, 8, 12, 16, 24,
32, 48, ...: a size is padded by less than half, and there are two buckets per doubling.
"""

from __future__ import annotations

__all__ = ["bucket", "MEMBERS_MIN"]

#: The smallest member bucket beyond one: a batch of descents (or of points) is padded to
#: at least this many members, which cost nothing but their first evaluation. (A single
#: descent stays one wide: its program compiles in 60% of the time.)
MEMBERS_MIN = 32


def bucket(n: int, low: int = 1) -> int:
    """The smallest bucket ``>= max(n, low)``.

    Examples:
      >>> from potnav.fields.buckets import bucket
      >>> [bucket(n) for n in (1, 2, 3, 5, 7, 20, 100, 120, 1001)]
      [1, 2, 3, 6, 8, 24, 128, 128, 1024]
    """
    n = max(int(n), int(low), 1)
    p = 1 << (n - 1).bit_length()
    three = 3 * p // 4
    return three if p >= 4 and three >= n else p
