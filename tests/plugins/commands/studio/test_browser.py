"""The studio's whole flow in real Chromium (tests/web/studio.js): open a clip, a box and a
click, every frame's mask shown, a frame corrected by brush and propagated, a short run whose
live picture changes at least twice, a Lottie downloaded that rlottie plays, and a second run
compared with the first side by side. The screenshots
go to docs/studio.md with ``DMT_WRITE_DOC_PICTURES=1``."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from dmt_core.testing import samples
from tests.plugins.exporters.test_browser import CHROMIUM, READY, WEB
from tests.support import REPO

pytest.importorskip("starlette", reason="pip install 'dmt-sketch[studio]'")
pytest.importorskip("uvicorn", reason="pip install 'dmt-sketch[studio]'")
pytestmark = pytest.mark.skipif(
    not READY,
    reason="needs Debian's chromium and `npm install` in tests/web (make test tries both)",
)

IMAGES = REPO / "docs" / "images"


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


#: The studio's token, as dmt studio makes one up: the page must carry it everywhere.
TOKEN = "browser-token"


@pytest.fixture
def studio_url(tmp_path: Path):
    import uvicorn

    from dmt_plugins.commands.studio.app import create_app
    from dmt_plugins.commands.studio.workspace import Workspace

    samples.write_demo_clip(tmp_path / "clips" / "fish", frames=12, size=160)
    app = create_app(Workspace([tmp_path / "clips"], tmp_path / "work"), token=TOKEN)
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        time.sleep(0.05)
    yield f"http://127.0.0.1:{port}"
    server.should_exit = True
    thread.join(timeout=10)


def test_the_whole_flow_in_chromium(studio_url: str, tmp_path: Path) -> None:
    from tests.plugins.exporters.test_players import rlottie_frames

    out = tmp_path / "shots"
    out.mkdir()
    spec = tmp_path / "spec.json"
    opened = f"{studio_url}/?token={TOKEN}"  # the address dmt studio prints
    spec.write_text(
        json.dumps(
            {
                "chromium": CHROMIUM,
                "url": opened,
                "out": str(out),
                "clip": "fish/frames",
                "iterations": 150,
            }
        )
    )
    done = subprocess.run(
        ["node", str(WEB / "studio.js"), str(spec)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=WEB,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads((out / "report.json").read_text())
    assert report["pictures"] >= 3, report["pictures"]  # the live sketch changed twice or more
    assert report["compared"] == 5  # the two runs' measures, a row each
    assert report["resumed"] == 85  # run-002 went on from 75 to 85 iterations
    assert report["erased"] > 50  # the eraser took pixels out of frame 4's mask
    assert report["clickCut"] > 50  # a - click on the body took pixels out of frame 0's mask
    assert "contradict each other" in report["contradiction"]  # said in the page
    # The one refusal is the contradicting clicks' (a 400 the page shows); nothing else failed.
    assert len(report["refused"]) == 1 and report["refused"][0].endswith("/correct"), report
    assert all("status of 400" in e for e in report["errors"]), report["errors"]
    assert all(url.startswith(studio_url) for url in report["requests"]), report["requests"]
    shown = rlottie_frames(out / "sketch.json", (0,))[0]
    assert (shown < 230).sum() > 50  # the downloaded Lottie plays, with ink (thin at 64 px)
    if os.environ.get("DMT_WRITE_DOC_PICTURES") == "1":
        for shot in sorted(out.glob("studio-*.png")):
            shutil.copy(shot, IMAGES / shot.name)
    assert np.all(
        [
            (out / f"studio-{n}.png").exists()
            for n in ("1-box", "2-masks", "3-corrected", "4-running", "5-exported", "6-compare")
        ]
    )
