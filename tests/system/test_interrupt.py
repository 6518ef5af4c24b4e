"""Ctrl-C / SIGTERM outside the optimisation: a clean one-line exit, nothing half-written."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

from dmt_core.testing import samples
from tests.support import reporting


def test_sigterm_while_tracking_leaves_nothing(tmp_path: Path) -> None:
    frames, _ = samples.write_demo_clip(tmp_path / "clip", frames=400, size=192)
    out = tmp_path / "out"
    out.mkdir()
    process = reporting.start(
        ["track", str(frames), "-o", str(out / "t.npz"), "-O", "tracker.points=4000"]
    )
    try:
        reporting.wait_until(process, "tracking", 1)  # 797 of 798 steps to go
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=reporting.HANG_GUARD_S)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert lines[-1].startswith("Error: interrupted; nothing was written"), stderr
    assert "Traceback" not in stderr
    assert list(out.iterdir()) == []


def test_a_real_sigterm_then_resume_gives_the_uninterrupted_result(tmp_path: Path) -> None:
    import numpy as np

    from dmt_core import SketchAnimation

    frames, masks = samples.write_demo_clip(tmp_path / "clip", frames=6, size=64)
    common = [
        str(frames),
        "--masks",
        str(masks),
        "--iterations",
        "24",
        "--strokes",
        "3",
        "--size",
        "32",
        "--checkpoint-every",
        "3",
        "--exporter",
        "dmt",
        "-q",
    ]
    base = [sys.executable, "-m", "dmt_cli", "run"]
    whole = subprocess.run(
        [*base, *common, "-o", str(tmp_path / "whole")], capture_output=True, text=True, timeout=600
    )
    assert whole.returncode == 0, whole.stderr
    out = tmp_path / "parts"
    process = reporting.start(["run", *common, "-o", str(out)])
    try:
        # Iteration 5 of 24 under way: the checkpoint of iteration 3 is written, 19 steps to go.
        reporting.wait_until(process, "optimising", 4)
        assert (out / "checkpoint.npz").is_file()
        process.send_signal(signal.SIGTERM)
        _, stderr = process.communicate(timeout=reporting.HANG_GUARD_S)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 1, f"not interrupted (rc {process.returncode}): {stderr}"
    assert "--resume" in stderr and "Traceback" not in stderr
    resumed = subprocess.run(
        [*base, *common, "-o", str(out), "--resume"], capture_output=True, text=True, timeout=600
    )
    assert resumed.returncode == 0, resumed.stderr
    a = SketchAnimation.load(tmp_path / "whole" / "animation.dmt")
    b = SketchAnimation.load(out / "animation.dmt")
    np.testing.assert_array_equal(a.coefficients, b.coefficients)
