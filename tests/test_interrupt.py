"""Ctrl-C / SIGTERM outside the optimisation: a clean one-line exit, nothing half-written."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

from dmt_core import samples


def test_sigterm_while_tracking_leaves_nothing(tmp_path: Path) -> None:
    frames, _ = samples.write_demo_clip(tmp_path / "clip", frames=400, size=192)
    out = tmp_path / "out"
    out.mkdir()
    command = [sys.executable, "-m", "dmt_cli", "track", str(frames), "-o", str(out / "t.npz"),
               "-O", "tracker.points=4000"]  # fmt: skip
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(6)  # imports, then well into 2 x 399 tracking steps
        assert process.poll() is None, "tracking finished before the signal: make the clip longer"
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert lines[-1].startswith("Error: interrupted; nothing was written"), stderr
    assert "Traceback" not in stderr
    assert list(out.iterdir()) == []
