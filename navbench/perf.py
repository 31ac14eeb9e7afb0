"""Process-level tuning for the engine's many mid-size NumPy temporaries.

glibc hands every freed block over 128 KiB back to the OS, so the next
temporary of that size page-faults in again; a batch of 64 worlds makes many
such temporaries per step. Raising the mmap and trim thresholds keeps them
in the heap (measured 5-10 % per engine step here, see ``../shared/performance.md``).
Results never depend on it. navbench's own processes (the CLI, sweep
workers) call :func:`tune_allocator`; a library user may call it too.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 16 * 2**20  #: bytes: blocks below this come from the heap
TRIM_THRESHOLD = 64 * 2**20  #: bytes of free heap kept before returning memory to the OS

_tuned = False


def tune_allocator():
    """Raise glibc's mmap and trim thresholds once per process; a no-op elsewhere. Returns True if applied."""
    global _tuned
    if _tuned or not sys.platform.startswith("linux"):
        return _tuned
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        _tuned = bool(libc.mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(
            libc.mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD))
    except (OSError, AttributeError):  # not glibc (e.g. musl)
        _tuned = False
    return _tuned
