"""One clip of a batch on a worker: its inputs read where the driver has them when this node
sees them, else unpacked from the bytes shipped with the task into a node-local scratch folder;
the pipeline run in this process (:func:`dmt_core.pipeline.runner.run_selection`, as ``dmt
run`` does); its outputs returned as bytes.

The scratch folder is named by the job's digest and kept until the clip succeeds, so a retry on
the same node (Ray retries a task whose worker died) finds the run's checkpoint and resumes it
(``resume`` in its output settings) instead of starting again. Each new checkpoint is also sent to a
:class:`CheckpointKeeper` off the node (the driver's board), so a retry on another node, after
this one was lost, resumes from it too.
"""

from __future__ import annotations

import io
import os
import shutil
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from dmt_core.data.atomic import atomic_path
from dmt_core.errors import DmtError, InputError, os_error_message
from dmt_core.evaluation.run_report import write_report
from dmt_core.pipeline.output.memory import peak_rss_mib
from dmt_core.pipeline.output.run_folder import CHECKPOINT_NAME, RECORD_NAME
from dmt_core.pipeline.runner import run_selection
from dmt_core.pipeline.settings.selection import MaskInput
from dmt_core.progress import ProgressCallback
from dmt_plugins.commands.batch.manifest import ClipJob
from dmt_plugins.commands.batch.transport import collect, unpack


def scratch_root() -> Path:
    """Where this node keeps the clips it is working on: ``$DMT_BATCH_SCRATCH``, else
    ``dmt-batch`` in the temporary folder."""
    return Path(os.environ.get("DMT_BATCH_SCRATCH") or Path(tempfile.gettempdir()) / "dmt-batch")


#: Seconds between two looks at the run's checkpoint for a new version to send to the keeper.
SHIP_EVERY = 0.5


class CheckpointKeeper(Protocol):
    """Somewhere off the worker's node that holds each clip's latest checkpoint (the driver's
    board in :mod:`.driver`), so that a clip whose node was lost resumes on another one."""

    def begin(self, digest: str) -> tuple[int, bytes | None]:
        """The clip ``digest`` starts: the starts it has had in this batch, this one included,
        and the bytes of its latest checkpoint (None before its first)."""
        ...

    def keep(self, digest: str, data: bytes) -> None:
        """The clip ``digest`` wrote a new checkpoint: its bytes."""
        ...


@dataclass(frozen=True)
class ClipResult:
    """What a worker sends back: ``status`` ``"done"`` (with ``files``) or ``"failed"`` (with a
    one-line ``error``), the seconds it ran and how many attempts the clip took."""

    name: str
    status: str
    error: str = ""
    seconds: float = 0.0
    attempts: int = 1
    resumed: bool = False
    node: str = ""
    peak_rss_mib: float | None = None
    files: dict[str, bytes] = field(default_factory=dict)


def run_clip(
    job: ClipJob,
    packed: dict[str, Any],
    threads: int = 0,
    root: Path | None = None,
    report: bool = False,
    progress: ProgressCallback | None = None,
    keeper: CheckpointKeeper | None = None,
) -> ClipResult:
    """Run ``job`` (its inputs ``packed``: option -> :func:`transport.pack`, or none for inputs
    every worker sees) with ``threads`` torch threads (0: torch's default); with ``report``,
    ``dmt report`` after it (a report that fails is noted in ``error``, the clip still done);
    ``progress`` receives the run's stages; ``keeper`` receives its checkpoints and gives back
    the latest when this node has none."""
    started = time.perf_counter()
    digest = job.digest()
    scratch = (root or scratch_root()) / digest
    out = scratch / "out"
    attempts = _count_attempt(scratch)
    if keeper is not None:
        starts, kept = keeper.begin(digest)
        attempts = max(attempts, starts)  # this node's count spans batches, the keeper's nodes
        _restore(out / CHECKPOINT_NAME, kept)
    (scratch / "pid").write_text(str(os.getpid()))  # which process works on it, for operators
    try:
        local = {
            key: _local_input(path, packed.get(key), scratch / "inputs" / key)
            for key, path in job.inputs.items()
        }
    except InputError as refused:
        shutil.rmtree(scratch, ignore_errors=True)
        return ClipResult(job.name, "failed", str(refused), time.perf_counter() - started, attempts)
    resumed = (out / CHECKPOINT_NAME).is_file() and not (out / RECORD_NAME).is_file()
    if out.exists() and not resumed:
        shutil.rmtree(out)  # killed before its first checkpoint: start again
    with _shipping(out / CHECKPOINT_NAME, digest, keeper):
        error = _quietly(threads, lambda: _run(job, local, out, resumed, threads, progress))
    for key, path in local.items():  # name the user's files, not this worker's copies
        error = error.replace(str(path), str(job.inputs[key]))
    seconds = time.perf_counter() - started
    if error:
        shutil.rmtree(scratch, ignore_errors=True)
        return ClipResult(job.name, "failed", error, seconds, attempts, resumed)
    note = _quietly(threads, lambda: write_report(out)) if report else ""
    files = collect(out)
    shutil.rmtree(scratch, ignore_errors=True)
    return ClipResult(
        job.name,
        "done",
        f"report: {note}" if note else "",
        time.perf_counter() - started,
        attempts,
        resumed,
        peak_rss_mib=peak_rss_mib(),
        files=files,
    )


def _local_input(original: Path, packed: dict[str, Any] | None, into: Path) -> Path:
    """The input where the driver has it, when this worker sees the same file (one machine, a
    shared filesystem: the run then records the user's path), else its shipped copy."""
    if original.exists():
        return original
    if packed is None:
        raise InputError(
            f"{str(original)!r} is not on this worker and was not shipped (--shared-files): put "
            "it on a filesystem every node sees, or leave --shared-files out"
        )
    return unpack(packed, into)


def _restore(checkpoint: Path, kept: bytes | None) -> None:
    """Put the keeper's checkpoint where the run resumes from, unless this node has its own
    (as new as the keeper's or newer: the keeper's is a copy of one written here)."""
    if kept is None or checkpoint.is_file():
        return
    shutil.rmtree(checkpoint.parent, ignore_errors=True)  # a start killed before its first
    checkpoint.parent.mkdir(parents=True)
    with atomic_path(checkpoint, force=False) as temp:
        Path(temp).write_bytes(kept)


@contextmanager
def _shipping(checkpoint: Path, digest: str, keeper: CheckpointKeeper | None) -> Iterator[None]:
    """While the block runs, send each new version of ``checkpoint`` to ``keeper``."""
    if keeper is None:
        yield
        return
    stop = threading.Event()

    def watch() -> None:
        sent = _version(checkpoint)  # a restored or resumed one: the keeper has it already
        while not stop.wait(SHIP_EVERY):
            version = _version(checkpoint)
            if version is not None and version != sent:
                # Checkpoints are replaced by a rename, so an open file is always whole.
                keeper.keep(digest, checkpoint.read_bytes())
                sent = version

    watcher = threading.Thread(target=watch, name="dmt-batch-checkpoints", daemon=True)
    watcher.start()
    try:
        yield
    finally:
        stop.set()
        watcher.join()


def _version(path: Path) -> tuple[int, int, int] | None:
    """What changes when ``path`` is replaced (inode, size, modification time), or None."""
    try:
        stat = path.stat()
    except FileNotFoundError:
        return None
    return stat.st_ino, stat.st_size, stat.st_mtime_ns


def _count_attempt(scratch: Path) -> int:
    scratch.mkdir(parents=True, exist_ok=True)
    marker = scratch / "attempts"
    count = int(marker.read_text()) + 1 if marker.is_file() else 1
    marker.write_text(str(count))
    return count


def _run(
    job: ClipJob,
    local: dict[str, Path],
    out: Path,
    resumed: bool,
    threads: int,
    progress: ProgressCallback | None,
) -> None:
    masks = MaskInput(local.get("mask"), local.get("masks"))
    selection = job.selection(resume=resumed, threads=threads, masks=masks)
    run_selection(local["video"], out, selection, tracks=local.get("tracks"), progress=progress)


def _quietly(threads: int, work: Callable[[], object]) -> str:
    """Run ``work`` with ``threads`` torch and OpenCV threads (0: as they are) and its output
    (notes, library messages) kept off the worker's console; its one-line error, or ''."""
    if threads:
        import cv2
        import torch

        # Both pools follow the clip's CPUs, or workers sharing a node oversubscribe it.
        torch.set_num_threads(threads)
        cv2.setNumThreads(threads)
    output = io.StringIO()
    try:
        with redirect_stdout(output), redirect_stderr(output):
            work()
    except DmtError as error:
        return str(error)
    except OSError as error:
        return os_error_message(error)
    except KeyboardInterrupt:
        return "interrupted"
    return ""
