"""Running a batch's clips as Ray tasks and writing what comes back.

Ray is embedded (a local instance with this machine's CPUs and GPUs, no dashboard, shut down at
the end) unless an address joins a running cluster. Each clip is one task asking for
``cpus_per_clip`` CPUs and ``gpus_per_clip`` GPUs; Ray retries a task whose worker or node dies,
and the retry resumes from the clip's latest checkpoint, kept on its node's scratch and, for
when that node is gone, by the board on the driver's node (:mod:`.worker`). Results
are written by the driver, each clip's folder atomically, so OUTROOT holds only finished clips
and running the same command again skips them.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from dmt_core.data.atomic import atomic_path
from dmt_core.pipeline.output import run_folder
from dmt_plugins.commands.batch.cluster import first_line, ray_session
from dmt_plugins.commands.batch.manifest import ClipJob
from dmt_plugins.commands.batch.transport import pack, write_files
from dmt_plugins.commands.batch.worker import ClipResult, run_clip

RECORD_NAME = "batch.json"


@dataclass(frozen=True)
class BatchSettings:
    """How a batch runs: ``address`` of a Ray cluster (None: embedded), resources per clip, the
    retries of a clip whose worker died, whether each clip gets its ``dmt report``, whether
    inputs travel with the tasks (``ship_inputs``; off when every worker sees the driver's
    files) and how many clips are submitted ahead (``max_in_flight``)."""

    address: str | None = None
    cpus_per_clip: float = 1.0
    gpus_per_clip: float = 0.0
    retries: int = 3
    report: bool = True
    ship_inputs: bool = True
    max_in_flight: int = 0  # 0: twice what the cluster runs at once


@dataclass
class ClipRecord:
    """One clip's line of batch.json."""

    name: str
    status: str  # done | failed | skipped (finished by an earlier batch)
    error: str = ""
    wall_s: float | None = None
    attempts: int | None = None
    resumed: bool = False
    final_loss: float | None = None
    node: str = ""
    worker_peak_rss_mib: float | None = None


#: (counts, running) -> None, called twice a second: counts of clips ``done``, ``failed`` and
#: ``running``; running clip name -> its stage, e.g. ``"optimising 120/300"``.
Display = Callable[[dict[str, int], dict[str, str]], None]

#: Seconds between a worker's progress reports.
REPORT_EVERY = 0.5


class _Board:
    """What the driver knows of the running clips: each one's latest stage, for the display,
    and its starts and latest checkpoint (a :class:`~.worker.CheckpointKeeper`), for a retry
    on another node. A Ray actor on the driver's node, so it outlives any worker's node."""

    def __init__(self) -> None:
        self.stages: dict[str, str] = {}
        self.starts: dict[str, int] = {}
        self.checkpoints: dict[str, bytes] = {}

    def report(self, name: str, stage: str) -> None:
        self.stages[name] = stage

    def snapshot(self) -> dict[str, str]:
        return dict(self.stages)

    def begin(self, digest: str) -> tuple[int, bytes | None]:
        self.starts[digest] = self.starts.get(digest, 0) + 1
        return self.starts[digest], self.checkpoints.get(digest)

    def keep(self, digest: str, data: bytes) -> None:
        self.checkpoints[digest] = data

    def kept(self) -> list[str]:
        """The clips (digests) whose checkpoint the board holds now: what a retry on another
        node would resume."""
        return list(self.checkpoints)

    def forget(self, digest: str) -> None:
        """The clip is over: its checkpoint is not needed any more."""
        self.checkpoints.pop(digest, None)


@dataclass(frozen=True)
class _BoardKeeper:
    """The board as a worker's :class:`~.worker.CheckpointKeeper`."""

    board: Any

    def begin(self, digest: str) -> tuple[int, bytes | None]:
        import ray

        return ray.get(self.board.begin.remote(digest))

    def keep(self, digest: str, data: bytes) -> None:
        self.board.keep.remote(digest, data)


def run_batch(
    jobs: Sequence[ClipJob], outroot: Path, settings: BatchSettings, display: Display | None
) -> list[ClipRecord]:
    """Run every job not already finished in ``outroot``; their records, in job order."""
    records = {
        job.name: ClipRecord(job.name, "skipped") for job in jobs if (outroot / job.name).is_dir()
    }
    todo = [job for job in jobs if job.name not in records]
    if todo:
        with ray_session(settings.address) as ray:
            outroot.mkdir(parents=True, exist_ok=True)  # not before Ray is there
            records.update(_run(ray, todo, outroot, settings, display))
    ordered = [records[job.name] for job in jobs]
    for record in ordered:
        if record.status in ("done", "skipped"):
            record.final_loss = _final_loss(outroot / record.name)
    _write_record(outroot, ordered)
    return ordered


def _run(
    ray: Any,
    todo: Sequence[ClipJob],
    outroot: Path,
    settings: BatchSettings,
    display: Display | None,
) -> dict[str, ClipRecord]:
    """Submit the clips, a few more than the cluster can run at once (so the driver holds only
    those clips' input bytes), write each result as it arrives, show progress meanwhile."""
    task = ray.remote(_task).options(
        num_cpus=settings.cpus_per_clip,
        num_gpus=settings.gpus_per_clip,
        max_retries=settings.retries,
    )
    threads = max(1, int(settings.cpus_per_clip))
    board = _start_board(ray)
    waiting = list(todo)
    limit = settings.max_in_flight or _in_flight_limit(ray, settings)
    pending: dict[Any, ClipJob] = {}
    records: dict[str, ClipRecord] = {}
    counts = {"done": 0, "failed": 0, "running": 0}
    while waiting or pending:
        while waiting and len(pending) < limit:
            job = waiting.pop(0)
            packed = {k: pack(v) for k, v in job.inputs.items()} if settings.ship_inputs else {}
            pending[task.remote(job, packed, threads, settings.report, board)] = job
        counts["running"] = len(pending)
        if display:
            running = {job.name for job in pending.values()}
            stages = ray.get(board.snapshot.remote())
            display(counts, {k: v for k, v in stages.items() if k in running})
        ready, _ = ray.wait(list(pending), num_returns=1, timeout=REPORT_EVERY)
        for ref in ready:
            job = pending.pop(ref)
            board.forget.remote(job.digest())
            record = _receive(ray, ref, job, outroot)
            records[job.name] = record
            counts[record.status] += 1
    counts["running"] = 0
    if display:
        display(counts, {})
    return records


def _start_board(ray: Any) -> Any:
    """The board actor, on the driver's node (it needs no CPU, so it fits on any node)."""
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    # Not soft: Ray's soft affinity places a CPU-less actor elsewhere (seen on a head node with
    # no CPUs), where losing that node would lose the board.
    here = NodeAffinitySchedulingStrategy(ray.get_runtime_context().get_node_id(), soft=False)
    return ray.remote(num_cpus=0)(_Board).options(scheduling_strategy=here).remote()


def _in_flight_limit(ray: Any, settings: BatchSettings) -> int:
    """Twice the clips the cluster can run at once (by CPUs, and GPUs when clips ask for them)."""
    resources = ray.cluster_resources()
    fits = resources.get("CPU", 1) / settings.cpus_per_clip
    if settings.gpus_per_clip:
        fits = min(fits, resources.get("GPU", 0) / settings.gpus_per_clip)
    return max(1, int(2 * fits))


def _task(
    job: ClipJob, packed: dict[str, Any], threads: int, report: bool, board: Any
) -> ClipResult:
    import dataclasses

    import ray

    result = run_clip(
        job,
        packed,
        threads,
        report=report,
        progress=_reporter(board, job.name),
        keeper=_BoardKeeper(board),
    )
    return dataclasses.replace(result, node=ray.get_runtime_context().get_node_id())


def _reporter(board: Any, name: str) -> Any:
    """A progress callback sending the clip's stage to the board at most every REPORT_EVERY s."""
    import time

    last = [0.0]

    def forward(update: Any) -> None:
        now = time.monotonic()
        if update.done or now - last[0] >= REPORT_EVERY:
            last[0] = now
            total = f"/{int(update.total)}" if update.total else ""
            board.report.remote(name, f"{update.stage} {int(update.completed)}{total}")

    return forward


def _receive(ray: Any, ref: Any, job: ClipJob, outroot: Path) -> ClipRecord:
    try:
        result: ClipResult = ray.get(ref)
    except Exception as error:
        return ClipRecord(job.name, "failed", f"{type(error).__name__}: {first_line(error)}")
    if result.status == "done":
        with atomic_path(outroot / job.name, force=False, directory=True) as folder:
            write_files(result.files, Path(folder))
    return ClipRecord(
        job.name,
        result.status,
        result.error,
        round(result.seconds, 2),
        result.attempts,
        result.resumed,
        node=result.node,
        worker_peak_rss_mib=result.peak_rss_mib,
    )


def _final_loss(folder: Path) -> float | None:
    try:
        losses = json.loads((folder / run_folder.RECORD_NAME).read_text())["losses"]
        return round(float(losses[-1]["total"]), 6) if losses else None
    except (OSError, ValueError, KeyError, IndexError, TypeError):
        return None


def _write_record(outroot: Path, records: list[ClipRecord]) -> None:
    outroot.mkdir(parents=True, exist_ok=True)
    data = {
        "clips": [asdict(r) for r in records],
        "failed": sum(r.status == "failed" for r in records),
    }
    with atomic_path(outroot / RECORD_NAME, force=True) as temp:
        Path(temp).write_text(json.dumps(data, indent=2) + "\n")
