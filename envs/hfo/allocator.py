"""Keep glibc's allocator from returning big tensor buffers to the system after every use.

The simulator allocates and frees tensors of a few MB every cycle (e.g. the ``[B, P, K]`` ball-path
distances). By default glibc serves allocations above 128 KB with ``mmap`` and unmaps them on
``free``, so every cycle pays for fresh pages (page faults and zeroing): measured here, 20-30 % of
a scripted cycle at B = 4096. Raising ``M_MMAP_THRESHOLD`` and ``M_TRIM_THRESHOLD`` lets freed
buffers be reused instead. The setting is process-wide; it only changes when memory goes back to
the system, not how much the simulator uses at its peak.

Set ``PLASTIC_KEEP_MALLOC=1`` to leave the allocator alone. A no-op where glibc is absent.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os

__all__ = ["tune_allocator"]

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_done = False


def tune_allocator(threshold_bytes: int = 1 << 30) -> bool:
    """Raise glibc's mmap and trim thresholds once per process; True if it took effect."""
    global _done
    if _done or os.environ.get("PLASTIC_KEEP_MALLOC") == "1":
        return _done
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    _done = bool(mallopt(_M_MMAP_THRESHOLD, threshold_bytes)) and bool(
        mallopt(_M_TRIM_THRESHOLD, 2 * threshold_bytes)
    )
    return _done
