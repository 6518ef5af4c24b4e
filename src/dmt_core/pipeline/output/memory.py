"""The process's peak memory, read the right way on each platform (nothing Unix-only at
import time)."""

from __future__ import annotations

import sys


def peak_rss_mib() -> float | None:
    """Peak resident set size of this process in MiB, or None where it cannot be read.

    ``ru_maxrss`` is KiB on Linux and the BSDs but bytes on macOS; Windows has no ``resource``
    module and reports its peak working set through ``GetProcessMemoryInfo``.
    """
    if sys.platform == "win32":
        return _windows_peak_mib()
    try:
        import resource
    except ImportError:  # pragma: no cover - a platform with neither
        return None
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    unit = 1 if sys.platform == "darwin" else 1024
    return round(peak * unit / 2**20, 1)


def _windows_peak_mib() -> float | None:  # pragma: no cover - exercised on Windows only
    import ctypes
    from ctypes import wintypes

    class Counters(ctypes.Structure):
        _fields_ = [
            ("cb", wintypes.DWORD),
            ("PageFaultCount", wintypes.DWORD),
            ("PeakWorkingSetSize", ctypes.c_size_t),
            ("WorkingSetSize", ctypes.c_size_t),
            ("QuotaPeakPagedPoolUsage", ctypes.c_size_t),
            ("QuotaPagedPoolUsage", ctypes.c_size_t),
            ("QuotaPeakNonPagedPoolUsage", ctypes.c_size_t),
            ("QuotaNonPagedPoolUsage", ctypes.c_size_t),
            ("PagefileUsage", ctypes.c_size_t),
            ("PeakPagefileUsage", ctypes.c_size_t),
        ]

    counters = Counters()
    counters.cb = ctypes.sizeof(Counters)
    try:  # ctypes.windll exists on Windows only, where this runs: no stub has it elsewhere
        process = ctypes.windll.kernel32.GetCurrentProcess()  # type: ignore[attr-defined]
        ok = ctypes.windll.psapi.GetProcessMemoryInfo(  # type: ignore[attr-defined]
            process, ctypes.byref(counters), counters.cb
        )
    except (AttributeError, OSError):
        return None
    return round(counters.PeakWorkingSetSize / 2**20, 1) if ok else None


def torch_peak_mib(device: str) -> float | None:
    """The torch allocator's peak on a CUDA device in MiB (None on CPU, which has none)."""
    if not device.startswith("cuda"):
        return None
    import torch

    return round(torch.cuda.max_memory_allocated(device) / 2**20, 1)
