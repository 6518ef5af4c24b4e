"""`dmt report`: one self-contained page per run, checked as text and in headless Chromium."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from dmt_cli.main import cli
from dmt_core import SketchAnimation, get_plugin
from dmt_core.evaluation.evaluate import render_ink
from dmt_core.testing import samples
from tests.support import WEB

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
BROWSER = CHROMIUM and shutil.which("node") and (WEB / "node_modules/playwright-core").exists()


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    clip = tmp_path_factory.mktemp("clip")
    frames, masks = samples.write_demo_clip(clip, frames=8, size=96)
    out = clip / "out"
    args = [
        "run",
        frames,
        "--masks",
        masks,
        "--fps",
        8,
        "-o",
        out,
        "--iterations",
        5,
        "--strokes",
        4,
        "--size",
        64,
        "--exporter",
        "dmt",
        "-q",
    ]
    result = CliRunner().invoke(cli, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    report = CliRunner().invoke(cli, ["report", str(out), "-q"])
    assert report.exit_code == 0, report.output
    return out


def payload(page: str) -> dict:
    found = re.search(r'<script id="data" type="application/json">(.*?)</script>', page, re.S)
    assert found is not None
    return json.loads(found.group(1))


def test_page_holds_everything_inline(run_folder: Path) -> None:
    page = (run_folder / "report.html").read_text()
    data = payload(page)
    animation = SketchAnimation.load(run_folder / "animation.dmt")
    assert len(data["video"]) == len(data["sketch"]) == 8
    assert np.array(data["trajectories"]).shape == (4, 4, 8, 2)  # (S, P, F, 2)
    assert all(uri.startswith("data:image/") for uri in data["video"] + data["sketch"])
    # Nothing to fetch: no src/href other than data: URIs or set by the script, no links.
    assert not re.search(r'(src|href)="(?!data:)', page)
    assert "<link" not in page and "default-src 'none'" in page
    record = json.loads((run_folder / "run.json").read_text())
    curves = re.findall(r'<polyline class="loss" data-term="(\w+)"', page)
    assert curves == ["total", *record["losses_used"]]
    assert '<table id="metrics">' in page and "temporal jitter" in page
    assert animation.num_strokes == 4


def test_refuses_to_overwrite_and_needs_a_run(run_folder: Path, tmp_path: Path) -> None:
    again = CliRunner().invoke(cli, ["report", str(run_folder), "-q"])
    assert again.exit_code == 1 and "--force" in again.output
    empty = CliRunner().invoke(cli, ["report", str(tmp_path), "-q"])
    assert empty.exit_code == 1 and "no animation.dmt" in empty.output


@pytest.mark.skipif(
    not BROWSER,
    reason="the report page is not opened in a real browser here: it needs Debian's "
    "chromium and `npm install` in tests/web (make test tries both)",
)
def test_chromium_plays_the_chosen_frame_offline(run_folder: Path, tmp_path: Path) -> None:
    frame = 5
    page = run_folder / "report.html"
    spec = tmp_path / "spec.json"
    shot = tmp_path / "shot.png"
    spec.write_text(
        json.dumps(
            {
                "chromium": CHROMIUM,
                "url": page.as_uri(),
                "out": str(shot),
                "frame": frame,
                "width": 1200,
                "height": 900,
            }
        )
    )
    done = subprocess.run(
        ["node", str(WEB / "report.js"), str(spec)],
        capture_output=True,
        text=True,
        timeout=180,
        cwd=WEB,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    state = json.loads(done.stdout.strip().splitlines()[-1])
    assert state["requests"] == [page.as_uri()]  # the page itself and nothing else
    assert state["errors"] == [] and state["frame"] == frame and state["count"] == 8
    x, y, width, height = (round(v) for v in state["sketch"])
    panel = Image.open(shot).convert("L").crop((x + 1, y + 1, x + width - 1, y + height - 1))
    shown = np.asarray(panel.resize((64, 64), Image.Resampling.BOX)) < 200
    animation = SketchAnimation.load(run_folder / "animation.dmt")
    times = animation.frame_times()
    ink = render_ink(animation, times, get_plugin("rasterizer", "soft"))
    expected = ink[frame] < 0.8
    other = ink[0] < 0.8

    def iou(a: np.ndarray, b: np.ndarray) -> float:
        return float((a & b).sum() / max(1, (a | b).sum()))

    assert iou(shown, expected) > 0.5
    assert iou(shown, expected) > iou(shown, other)


def test_track_metrics_come_from_the_runs_own_tracks(run_folder: Path) -> None:
    page = (run_folder / "report.html").read_text()
    rows = dict(re.findall(r"<tr><td>([^<]+)</td><td>([^<]+)</td>", page))
    assert rows["track adherence error"] != "&ndash;", rows
    assert float(rows["track adherence error"]) >= 0
    assert rows["flicker, motion-compensated"] != "&ndash;"


def test_page_shows_the_masks_the_run_used(run_folder: Path, tmp_path: Path) -> None:
    from dmt_core.pipeline.output.run_folder import load_canvas_masks

    masks, masker = load_canvas_masks(run_folder / "masks.npz")
    assert masker == "files" and masks.shape == (8, 64, 64) and 0.05 < masks.mean() < 0.9
    page = (run_folder / "report.html").read_text()
    assert "<h3>mask (files)</h3>" in page and len(payload(page)["masks"]) == 8
    # The masks over the whole clip: coverage per frame and a strip of thumbnails across it.
    assert '<svg id="coverage"' in page and page.count('class="thumb') == 8
    assert page.count('alt="mask" src="data:image/jpeg') == 8
    # Without the saved masks (a run by an older dmt) the page has no mask panel.
    older = tmp_path / "older"
    shutil.copytree(run_folder, older)
    (older / "masks.npz").unlink()
    (older / "report.html").unlink()
    assert CliRunner().invoke(cli, ["report", str(older), "-q", "--no-metrics"]).exit_code == 0
    page = (older / "report.html").read_text()
    assert "<h3>mask" not in page and payload(page)["masks"] is None
    assert 'id="coverage"' not in page


def test_damaged_saved_masks_are_one_line(run_folder: Path, tmp_path: Path) -> None:
    damaged = tmp_path / "damaged"
    shutil.copytree(run_folder, damaged)
    (damaged / "masks.npz").write_bytes(b"not a zip")
    result = CliRunner().invoke(cli, ["report", str(damaged), "-q", "--force"])
    assert result.exit_code == 1 and "masks.npz' is not a zip archive" in result.output


def test_coverage_chart_marks_the_frames_the_run_flagged(run_folder: Path, tmp_path: Path) -> None:
    """The chart shows the run's own checks (run.json), not checks redone on the canvas."""
    flagged = tmp_path / "flagged"
    shutil.copytree(run_folder, flagged)
    record = json.loads((flagged / "run.json").read_text())
    assert record["masks"]["problems"] == []  # the demo's true masks: nothing to flag
    record["masks"]["problems"] = [{"kind": "unsupported", "frames": [2, 3, 6]}]
    (flagged / "run.json").write_text(json.dumps(record))
    (flagged / "report.html").unlink()
    assert CliRunner().invoke(cli, ["report", str(flagged), "-q", "--no-metrics"]).exit_code == 0
    page = (flagged / "report.html").read_text()
    assert page.count('class="flagged"') == 3
    assert 'class="flagged"' not in (run_folder / "report.html").read_text()
