"""The host/device contract: the limits every size the kernels index must stay within.

Pure Python (no pyopencl), so that the bench and the FPGA model can read it too.
"""

from __future__ import annotations

# Kernels index every buffer with 32-bit signed ints (OpenCL C `int`, as an FPGA datapath
# wants), and some indices run a little past a count before a bound stops them (the four
# record lanes and a chunk's end in bin.cl, look-ahead prefetches): every element count and
# every counter stays below this, 2^16 short of 2^31, so no int index can wrap.
INDEX_LIMIT = 2 ** 31 - 2 ** 16

# setup.cl clips a triangle to at most CLR_MAX_POLY = 8 vertices and fans it into at most 6
# pieces: the first keeps its slot, the other 5 are counted in counters[0] (a 32-bit atomic).
MAX_APPENDED_PER_TRIANGLE = 5


class SizeLimitError(ValueError):
    """A buffer or counter whose element count would pass `INDEX_LIMIT`."""

    def __init__(self, name: str, count: int, itemsize: int):
        self.name, self.count, self.itemsize = name, int(count), int(itemsize)
        super().__init__(f"buffer {name!r} needs {self.count} elements ({self.count * self.itemsize} bytes), "
                         f"past the {INDEX_LIMIT} that the kernels' 32-bit indices address")


def check_count(name: str, count: int, itemsize: int) -> int:
    """`count` (Python int: no wrap), or SizeLimitError when a 32-bit index could not reach it."""
    count = int(count)
    if count < 0 or count > INDEX_LIMIT:
        raise SizeLimitError(name, count, itemsize)
    return count


def grown_capacity(needed: int, headroom: float, spare: int, limit: int = INDEX_LIMIT) -> int:
    """A capacity for `needed` entries with headroom (needed * headroom + spare), at most
    `limit`; SizeLimitError-free only when `needed` itself fits (callers check first)."""
    return min(int(needed * headroom) + spare, limit)
