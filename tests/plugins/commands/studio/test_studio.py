"""``dmt studio``'s endpoints through Starlette's test client: a clip opened, its object picked
and corrected, a run watched, stopped, resumed and exported; and the bad inputs: paths outside
the served folders, files that are not videos, boxes outside the frame, unknown options, a
missing token; each a clear error, nothing left behind, the server still serving."""

from __future__ import annotations

import base64
import io
import json
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from dmt_core import SketchAnimation
from dmt_core.testing import samples

pytest.importorskip("starlette", reason="pip install 'dmt-sketch[studio]'")
pytest.importorskip("httpx2", reason="pip install 'dmt-sketch[studio]'")

from starlette.testclient import TestClient

from dmt_plugins.commands.studio.app import create_app
from dmt_plugins.commands.studio.workspace import MaskingCancelled, Workspace

# 64 px: at 32 px an outline stroke is under half a pixel wide, and no pixel of it is dark
# enough for the edge measures the comparison shows.
FAST = {"iterations": 4, "strokes": 3, "size": 64, "fps": 8}
#: The studio's address as a browser on this machine asks for it (the guard's Host check).
LOCAL = "http://127.0.0.1:8765"
#: How the page sends a file.
FILE = {"Content-Type": "application/octet-stream"}


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory):
    root = tmp_path_factory.mktemp("studio")
    clips = root / "clips"
    samples.write_demo_clip(clips / "fish", frames=8, size=96)
    (root / "secret.txt").write_text("not yours")
    (clips / "link").symlink_to(root / "secret.txt")
    workspace = Workspace([clips], root / "work", max_upload_mib=0.05)
    with TestClient(create_app(workspace), base_url=LOCAL) as client:
        client.workspace = workspace  # the clips' state, for what the page cannot time
        yield client, clips, root


def opened(client) -> dict:
    answer = client.post("/api/clips/open", json={"path": "fish/frames"})
    assert answer.status_code == 200, answer.text
    return answer.json()


def picked(client, clip: dict) -> dict:
    body = {"frame": 0, "box": [10, 25, 70, 72], "points": [[40, 48, 1]]}
    answer = client.post(f"/api/clips/{clip['id']}/select", json=body)
    assert answer.status_code == 200, answer.text
    return answer.json()


def finished(client, key: str, timeout: float = 900) -> dict:
    """The run's final state; ``timeout`` only guards against a hang (a busy machine is slow)."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        state = client.get(f"/api/runs/{key}").json()
        if state["state"] in ("done", "failed", "stopped"):
            return state
        time.sleep(0.2)
    raise AssertionError(f"{key} did not finish in {timeout} s: {state}")


def test_the_page_and_its_files_are_served_from_the_package(served) -> None:
    client, _, _ = served
    page = client.get("/")
    assert page.status_code == 200 and "dmt studio" in page.text
    assert client.get("/static/app.js").status_code == 200
    # The page asks for nothing but its own server.
    for text in (page.text, client.get("/static/app.js").text):
        assert "http://" not in text and "https://" not in text


def test_a_clip_opens_lists_and_shows_its_frames(served) -> None:
    client, _, _ = served
    listed = [item["path"] for item in client.get("/api/clips").json()["available"]]
    assert "fish/frames" in listed and "fish/masks" not in listed  # masks are not clips
    clip = opened(client)
    assert (clip["frames"], clip["width"], clip["height"]) == (8, 96, 96)
    frame = client.get(f"/api/clips/{clip['id']}/frames/3.jpg?width=48")
    assert frame.status_code == 200 and Image.open(io.BytesIO(frame.content)).size == (48, 48)


@pytest.mark.parametrize(
    "path", ["../secret.txt", "/etc/passwd", "link", "fish/../../secret.txt", "nowhere.mp4"]
)
def test_paths_outside_the_served_folders_are_refused(served, path: str) -> None:
    client, _, root = served
    answer = client.post("/api/clips/open", json={"path": path})
    assert answer.status_code == 400
    error = answer.json()["error"]
    assert "outside the folders" in error or "does not exist" in error
    assert (
        not (root / "work" / "clips").exists()
        or len(list((root / "work" / "clips").iterdir())) <= 1
    )


def test_the_object_is_picked_on_every_frame_and_corrected(served) -> None:
    client, _, _ = served
    clip = opened(client)
    found = picked(client, clip)
    assert len(found["coverage"]) == 8 and min(found["coverage"]) > 0.02
    masking = client.get(f"/api/clips/{clip['id']}/masking").json()  # what the page polls
    assert masking["done"] and masking["completed"] == masking["total"] == 8
    mask = np.asarray(
        Image.open(io.BytesIO(client.get(f"/api/clips/{clip['id']}/masks/5.png").content))
    )
    assert mask.shape == (96, 96) and 0.02 < (mask > 127).mean() < 0.6
    for view, shape in (("tint", (96, 96, 4)), ("overlay", (96, 96, 3))):
        shown = client.get(f"/api/clips/{clip['id']}/masks/5.png?view={view}")
        assert np.asarray(Image.open(io.BytesIO(shown.content))).shape == shape, view
    wrong = client.get(f"/api/clips/{clip['id']}/masks/5.png?view=x-ray")
    assert wrong.status_code == 400 and "view 'x-ray'" in wrong.json()["error"]
    # A brushed correction of frame 4: the whole left half is the object now.
    painted = np.zeros((96, 96, 4), np.uint8)
    painted[:, :48] = 255
    buffer = io.BytesIO()
    Image.fromarray(painted).save(buffer, format="PNG")
    url = "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode()
    corrected = client.post(f"/api/clips/{clip['id']}/correct", json={"frame": 4, "mask": url})
    assert corrected.status_code == 200, corrected.text
    assert abs(corrected.json()["coverage"][4] - 0.5) < 0.01
    assert client.get("/api/clips").json()["open"][0]["keyframes"] == [0, 4]
    # Clicks edit that mask where they are: - cuts the brushed half, + adds to the other.
    clicked = client.post(
        f"/api/clips/{clip['id']}/correct", json={"frame": 4, "points": [[24, 48, 0], [72, 48, 1]]}
    )
    assert clicked.status_code == 200, clicked.text
    edited = (
        np.asarray(
            Image.open(io.BytesIO(client.get(f"/api/clips/{clip['id']}/masks/4.png").content))
        )
        > 127
    )
    assert not edited[48, 24] and edited[48, 72]
    assert edited[:, :48].mean() > 0.5 and edited[:, 48:].mean() < 0.5  # only near the clicks
    assert edited[:, :48].sum() < 96 * 48 and edited[:, 48:].any()


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ({"frame": 0, "box": [200, 200, 300, 300]}, "outside"),
        ({"frame": 99, "box": [10, 10, 50, 50]}, "frame 99 is not in the clip"),
        ({"frame": 0, "box": [10, 10]}, "box must be a list of 4 numbers"),
        ({"box": [10, 10, 50, 50]}, "lacks the field 'frame'"),
    ],
)
def test_bad_selections_are_refused(served, body: dict, message: str) -> None:
    client, _, _ = served
    clip = opened(client)
    answer = client.post(f"/api/clips/{clip['id']}/select", json=body)
    assert answer.status_code == 400 and message in answer.json()["error"], answer.text


def test_a_run_is_watched_forming_and_exported(served) -> None:
    client, _, _ = served
    clip = opened(client)
    picked(client, clip)
    run = client.post("/api/runs/new", json={"clip": clip["id"], "options": FAST}).json()
    state = finished(client, run["id"])
    assert state["state"] == "done", state
    assert len(state["losses"]) == FAST["iterations"]
    sketch = client.get(f"/api/runs/{run['id']}/sketch.svg")
    assert sketch.status_code == 200 and sketch.text.startswith("<svg")
    red = {"exporter": "lottie", "options": {"colour": "#ff0000"}}
    written = client.post(f"/api/runs/{run['id']}/export", json=red)
    assert written.status_code == 200, written.text
    download = client.get(written.json()["url"])
    document = json.loads(download.content)
    assert document["layers"][1]["nm"].startswith("stroke")
    refused = [
        ({"exporter": "nope"}, "unknown exporter"),
        ({"exporter": "png"}, "writes a folder"),
        ({"exporter": "lottie", "options": {"colur": "red"}}, "colur"),
    ]
    for body, message in refused:
        answer = client.post(f"/api/runs/{run['id']}/export", json=body)
        assert answer.status_code == 400 and message in answer.json()["error"], answer.text
    escape = client.get(f"/api/runs/{run['id']}/files/..%2F..%2Fsecret.txt")
    assert escape.status_code == 404


def test_masks_being_made_are_cancelled_and_nothing_of_them_kept(served) -> None:
    from dmt_plugins.commands.studio import masks

    client, _, _ = served
    clip = opened(client)
    cancel = f"/api/clips/{clip['id']}/masking/cancel"
    idle = client.post(cancel, json={})
    assert idle.status_code == 400 and "nothing to cancel" in idle.json()["error"]
    picked(client, clip)
    state = client.workspace.clip(clip["id"])
    keyframes, before = (
        sorted(state.keyframes),
        np.stack([masks.load_mask(state, k) for k in range(8)]),
    )

    def cancelled_midway(update) -> None:  # the page's cancel, at the third frame
        if update.completed >= 3:
            with_lock = client.post(cancel, json={})  # the request is being answered
            assert with_lock.status_code == 200
        state.note_masking(update)

    with pytest.raises(MaskingCancelled, match="cancelled; the clip's masks are as"):
        masks.correct(state, 4, np.ones((96, 96), bool), cancelled_midway)
    assert sorted(state.keyframes) == keyframes
    after = np.stack([masks.load_mask(state, k) for k in range(8)])
    np.testing.assert_array_equal(after, before)
    assert len(list((state.folder / "keyframes").iterdir())) == len(keyframes)
    assert (
        client.post(
            f"/api/clips/{clip['id']}/correct",  # the next one is not cancelled
            json={"frame": 4, "points": [[40, 48, 1]]},
        ).status_code
        == 200
    )


def test_a_run_stops_and_resumes_to_its_end(served) -> None:
    client, _, _ = served
    clip = opened(client)
    picked(client, clip)
    options = {**FAST, "iterations": 400}
    run = client.post("/api/runs/new", json={"clip": clip["id"], "options": options}).json()
    start = time.monotonic()
    while client.get(f"/api/runs/{run['id']}").json()["iteration"] < 3:
        assert time.monotonic() - start < 60
        time.sleep(0.05)
    live = client.get(f"/api/runs/{run['id']}/sketch.svg")
    assert live.status_code == 200 and live.text.startswith("<svg")  # the sketch as it forms
    client.post(f"/api/runs/{run['id']}/stop", json={})
    stopped = finished(client, run["id"])
    assert stopped["state"] == "stopped" and 3 <= stopped["iteration"] < 400
    resume = f"/api/runs/{run['id']}/resume"
    shaped = client.post(resume, json={"options": {"strokes": 4}})
    assert shaped.status_code == 400 and "strokes shapes the sketch" in shaped.json()["error"]
    changed = {"options": {"iterations": 420, "learning_rate": 0.5}}
    assert client.post(resume, json=changed).status_code == 200
    done = finished(client, run["id"])
    assert done["state"] == "done" and done["iteration"] == 420, done
    assert len(done["losses"]) == 420  # the curve goes on where it stopped
    _, _, root = served
    folder = root / "work" / "runs" / run["id"]
    assert json.loads((folder / "run.json").read_text())["config"]["learning_rate"] == 0.5
    result = SketchAnimation.load(folder / "animation.dmt")
    assert result.num_strokes == 3
    # A finished run goes on when asked for more iterations, and only then.
    again = client.post(resume, json={"options": {"iterations": 420}})
    assert again.status_code == 400 and "done its 420 iterations" in again.json()["error"]
    assert client.post(resume, json={"options": {"iterations": 424}}).status_code == 200
    assert finished(client, run["id"])["iteration"] == 424
    assert client.post(resume, json=["x"]).status_code == 400


@pytest.mark.parametrize(
    ("options", "message"),
    [({"strokez": 3}, "strokez"), ({"strokes": 0}, "strokes"), ("many", "options must be")],
)
def test_bad_run_options_are_refused_before_anything_runs(served, options, message) -> None:
    client, _, _ = served
    clip = opened(client)
    before = len(client.get("/api/runs").json()["runs"])
    answer = client.post("/api/runs/new", json={"clip": clip["id"], "options": options})
    assert answer.status_code == 400 and message in answer.json()["error"], answer.text
    assert len(client.get("/api/runs").json()["runs"]) == before


def test_a_failing_run_shows_its_error_and_the_server_goes_on(served) -> None:
    client, _, _ = served
    clip = opened(client)
    picked(client, clip)
    bad = {**FAST, "frames": "40:50"}  # valid as a setting, but the clip has 8 frames
    run = client.post("/api/runs/new", json={"clip": clip["id"], "options": bad}).json()
    state = finished(client, run["id"])
    assert state["state"] == "failed" and "select no frame" in state["error"]
    assert client.get("/api/clips").status_code == 200


def test_uploads_are_limited_and_must_be_videos(served) -> None:
    client, _, root = served
    uploads = root / "work" / "uploads"
    answer = client.post("/api/clips/upload?name=notes.txt", content=b"hello", headers=FILE)
    assert answer.status_code == 400 and "is not a video file" in answer.json()["error"]
    answer = client.post(
        "/api/clips/upload?name=clip.mp4", content=b"not a video at all", headers=FILE
    )
    assert answer.status_code == 400 and "cannot read video" in answer.json()["error"]
    answer = client.post("/api/clips/upload?name=big.mp4", content=b"x" * 100_000, headers=FILE)
    assert answer.status_code == 400 and "over the limit" in answer.json()["error"]
    assert not uploads.exists() or list(uploads.iterdir()) == []


def test_a_token_is_required_when_one_is_set(tmp_path: Path) -> None:
    (tmp_path / "clips").mkdir()
    app = create_app(Workspace([tmp_path / "clips"], tmp_path / "work"), token="s3cret")
    with TestClient(app, base_url=LOCAL) as client:
        assert client.get("/api/clips").status_code == 403
        assert client.get("/api/clips", headers={"X-Dmt-Token": "s3cret"}).status_code == 200
        assert client.get("/api/clips?token=s3cret").status_code == 200
        assert client.get("/api/clips?token=wrong").status_code == 403


def done_runs(client, clip: dict, count: int = 2) -> list[str]:
    """Keys of ``count`` finished runs of ``clip`` (made here where there are not enough)."""
    keys = [
        r["id"]
        for r in client.get("/api/runs").json()["runs"]
        if r["state"] == "done" and r["clip"] == clip["id"]
    ]
    while len(keys) < count:
        options = {**FAST, "seed": len(keys) + 7}
        run = client.post("/api/runs/new", json={"clip": clip["id"], "options": options}).json()
        assert finished(client, run["id"])["state"] == "done"
        keys.append(run["id"])
    return keys[:count]


def test_two_runs_are_compared_side_by_side(served) -> None:
    client, _, _ = served
    clip = opened(client)
    picked(client, clip)
    first, second = done_runs(client, clip)
    rows = client.get(f"/api/compare?runs={first},{second}").json()["runs"]
    assert [row["id"] for row in rows] == [first, second]
    for row in rows:
        assert row["edge_chamfer_video"] > 0 and row["jitter_video"] >= 0 and row["seconds"] > 0
    alone = client.get(f"/api/compare?runs={first}")
    assert alone.status_code == 400 and "two runs or more" in alone.json()["error"]
    missing = client.get(f"/api/compare?runs={first},run-999")
    assert missing.status_code == 404


def test_an_earlier_session_s_runs_reopen_with_their_options(served) -> None:
    client, clips, root = served
    clip = opened(client)
    picked(client, clip)
    keys = done_runs(client, clip)
    again = create_app(Workspace([clips], root / "work"))
    with TestClient(again, base_url=LOCAL) as later:
        runs = {r["id"]: r for r in later.get("/api/runs").json()["runs"]}
        report = later.get(f"/api/runs/{keys[0]}/report")
        assert report.status_code == 200 and "<html" in report.text.lower()
        for key in keys:
            assert runs[key]["state"] == "done" and runs[key]["options"]["strokes"] == 3
            assert len(runs[key]["losses"]) == runs[key]["options"]["iterations"]
            assert later.get(f"/api/runs/{key}/sketch.svg").text.startswith("<svg")
        fresh = later.post("/api/runs/new", json={"clip": clip["id"], "options": FAST}).json()
        later.post(f"/api/runs/{fresh['id']}/stop", json={})
        assert int(fresh["id"].split("-")[1]) > max(int(k.split("-")[1]) for k in keys)


def test_a_segmenter_picks_and_follows_the_object(tmp_path: Path, monkeypatch) -> None:
    """With ``--segmenter``'s files the box and clicks prompt it, and corrections are followed
    by the ``sam`` masker (a small segmenter of SAM 2's interface, tests/support/onnx_models.py)."""
    from dmt_plugins.commands.studio import masks
    from dmt_plugins.maskers.segmenter import OnnxSegmenter
    from tests.support.onnx_models import export_tiny_segmenter

    files = export_tiny_segmenter(tmp_path / "segmenter")
    _, truth_folder = samples.write_demo_clip(tmp_path / "clips" / "fish", frames=8, size=96)
    truth = np.stack([np.asarray(Image.open(p)) > 127 for p in sorted(truth_folder.iterdir())])
    workspace = Workspace([tmp_path / "clips"], tmp_path / "work", segmenter=files)
    decoded = []  # the segmenter's answers, so the test sees it (not GrabCut) made the masks
    original = OnnxSegmenter.decode
    monkeypatch.setattr(OnnxSegmenter, "decode", lambda *a: decoded.append(1) or original(*a))
    with TestClient(create_app(workspace), base_url=LOCAL) as client:
        clip = opened(client)
        body = {"frame": 0, "box": [0, 35, 52, 62], "points": [[25, 48, 1]]}
        assert client.post(f"/api/clips/{clip['id']}/select", json=body).status_code == 200
        state = workspace.clip(clip["id"])
        found = np.stack([masks.load_mask(state, k) for k in range(8)])
        shared = (found & truth).sum(axis=(1, 2)) / (found | truth).sum(axis=(1, 2))
        assert shared.min() > 0.5, shared
        assert len(decoded) >= 8  # the box's frame and every frame followed
        corrected = client.post(
            f"/api/clips/{clip['id']}/correct", json={"frame": 5, "points": [[56, 48, 1]]}
        )
        assert corrected.status_code == 200, corrected.text
        assert sorted(state.keyframes) == [0, 5]
        assert len(decoded) >= 8 + 1 + 6  # the clicks on frame 5, then the frames followed


def test_a_correction_propagates_out_to_its_neighbouring_keyframes_only(tmp_path: Path) -> None:
    """A correction between two keyframes propagates that stretch alone, and the masks come out
    as a propagation of every frame from the same keyframes would make them."""
    from dmt_core.pipeline.settings.selection import MaskInput, resolve_plugins
    from dmt_plugins.commands.studio import masks

    samples.write_demo_clip(tmp_path / "clips" / "fish", frames=12, size=96)
    workspace = Workspace([tmp_path / "clips"], tmp_path / "work")
    with TestClient(create_app(workspace), base_url=LOCAL) as client:
        clip = opened(client)
        picked(client, clip)
        key = f"/api/clips/{clip['id']}/correct"
        assert client.post(key, json={"frame": 8, "points": [[70, 48, 1]]}).status_code == 200
        assert client.post(key, json={"frame": 4, "points": [[50, 48, 1]]}).status_code == 200
        state = workspace.clip(clip["id"])
        assert sorted(state.keyframes) == [0, 4, 8]
        # Frames 0-8: nine, and the six between keyframes propagated from both sides.
        assert state.masking["total"] == 9 + 6
        keyframes = MaskInput(folder=state.folder / "keyframes")
        chosen = resolve_plugins([], ("masker",), keyframes).with_frame_count(12)
        whole = chosen.create_one("masker").masks(state.video)
        np.testing.assert_array_equal(masks.load_masks(state), whole)


def test_affected_frames_reach_the_neighbouring_keyframes() -> None:
    from dmt_plugins.commands.studio.masks import affected_frames

    assert affected_frames([0, 8], 4, 12) == (0, 9)
    assert affected_frames([0], 8, 12) == (0, 12)
    assert affected_frames([5], 2, 12) == (0, 6)
    assert affected_frames([0, 4, 8], 4, 12) == (0, 9)  # a keyframe corrected again


def test_mask_warnings_in_the_page_say_what_to_do_in_the_page() -> None:
    from dmt_plugins.commands.studio.masks import summary

    masks = np.zeros((20, 48, 48), bool)
    masks[:, 14:34, 14:34] = True  # a 20 px square...
    masks[10:15] = False
    masks[10:15, 21:27, 21:27] = True  # ...that shrinks to 6 px in frames 10-14
    found = summary(masks)
    assert [p["frames"] for p in found["problems"]] == [list(range(10, 15))]
    said = found["problems"][0]["what"]
    assert "correct its mask" in said and "--masks" not in said and "dmt mask" not in said
    assert found["correct_first"] == [12, 6]  # the middle of 10-14, then of 0-12
