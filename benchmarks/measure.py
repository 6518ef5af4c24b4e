"""Measuring for benchmarks: median times, and allocator peaks rather than process RSS.

On CPU, process RSS overstates what torch holds (glibc keeps freed arenas), so the peak is
reconstructed from the profiler's allocation events; on CUDA the allocator's own statistics are
used. ``saved_bytes`` counts what autograd keeps for the backward pass.
"""

from __future__ import annotations

import resource
import statistics
import time
from collections.abc import Callable
from typing import Any

import torch


def peak_allocated_bytes(function: Callable[[], Any], device: str = "cpu") -> int:
    """Peak bytes allocated by torch while ``function`` runs, above what was live before."""
    if device.startswith("cuda"):
        torch.cuda.synchronize()
        torch.cuda.reset_peak_memory_stats()
        before = torch.cuda.memory_allocated()
        function()
        torch.cuda.synchronize()
        return int(torch.cuda.max_memory_allocated() - before)
    with torch.profiler.profile(
        activities=[torch.profiler.ProfilerActivity.CPU], profile_memory=True
    ) as prof:
        function()
    # Allocations are charged to the innermost op that made them ("self" memory), frees to
    # "[memory]" events; replaying both in time order gives the live total and its peak.
    events = sorted(
        ((event.time_range.start, event.self_cpu_memory_usage) for event in prof.events()),
        key=lambda item: item[0],
    )
    live = peak = 0
    for _, change in events:
        live += change
        peak = max(peak, live)
    return int(peak)


def saved_bytes(function: Callable[[], Any]) -> int:
    """Bytes of tensors autograd saves for backward while ``function`` runs (each storage once)."""
    seen: dict[int, int] = {}

    def pack(tensor: torch.Tensor) -> torch.Tensor:
        storage = tensor.untyped_storage()
        seen[storage.data_ptr()] = storage.nbytes()
        return tensor

    with torch.autograd.graph.saved_tensors_hooks(pack, lambda tensor: tensor):
        function()
    return sum(seen.values())


def max_rss_bytes() -> int:
    """The process's peak resident set size so far (Linux reports kilobytes)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def median_ms(
    function: Callable[[], object], repeat: int, device: str = "cpu", warmup: int = 1
) -> float:
    """Median wall time of ``function`` in milliseconds over ``repeat`` calls, after ``warmup``;
    synchronises CUDA around each call."""
    for _ in range(warmup):
        function()
    samples = []
    for _ in range(repeat):
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        start = time.perf_counter()
        function()
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        samples.append(time.perf_counter() - start)
    return 1000 * statistics.median(samples)
