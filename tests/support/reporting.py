"""A dmt command in a child process that says how far it got: each progress update the core
reports is one line on the child's stdout (``stage completed total``), so a test can signal or
kill the command at a state the code reports, never after a sleep.

The child is the real ``dmt`` entry point (its signal handling included), run with ``-q``: a
quiet command hands its progress to :data:`dmt_cli.progress.forwarded_progress`, which this
script sets.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Sequence

from tests.support import HANG_GUARD_S

SCRIPT = """
import sys
from dmt_cli.main import main
from dmt_cli.progress import forwarded_progress

forwarded_progress.set(lambda u: print(u.stage, u.completed, u.total, flush=True))
main(sys.argv[1:])
"""


def start(arguments: Sequence[str]) -> subprocess.Popen[str]:
    """``dmt ARGUMENTS -q`` in a child process reporting its progress on stdout."""
    command = [sys.executable, "-c", SCRIPT, *arguments, "-q"]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_until(process: subprocess.Popen[str], stage: str, completed: int) -> None:
    """Read the child's progress until ``stage`` has ``completed`` steps or more; an
    AssertionError (with the child's stderr) where it ends before that."""
    assert process.stdout is not None
    for line in process.stdout:
        name, done, _ = line.split()
        if name == stage and float(done) >= completed:
            return
    process.wait(timeout=HANG_GUARD_S)
    stderr = process.stderr.read() if process.stderr else ""
    raise AssertionError(f"the command ended before {stage} {completed}: {stderr}")
