"""Accuracy, memory and speed of the builtin trackers.

- accuracy: on the rendered 3D animations (exact vertex tracks), each tracker is queried at the
  ground-truth points visible in frame 0 and scored over visible ground truth: median endpoint
  error, TAP-Vid delta_avg (share within 1, 2, 4, 8, 16 px, averaged) and occlusion accuracy (the
  share of (frame, point) pairs where the `visible` flag agrees). Also on the hand-annotated
  joints of two DAVIS sequences (BADJA), queried at their first annotated frame. Ground truth
  uses pixel (i, j) = [i, i + 1); it is shifted by -0.5 to dmt's centres-at-integers.
  On BADJA also PCK: the share of visible joints within 0.2 x sqrt(object area) (the DAVIS
  mask of the frame), the measure BADJA reports.
- memory: peak RSS of tracking 100 and 800 frames (the 309-frame render looped) with the same
  points, each in a fresh process.
- speed: frames per second at 854 x 480 (a DAVIS sequence) with 2000 and 10000 points, and the
  ratio to a bare loop of the same OpenCV calls.

    python benchmarks/tracking.py [--parts accuracy,memory,speed] [--output FILE.json]
"""

from __future__ import annotations

import argparse
import itertools
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from dmt_core import Video, get_plugin
from dmt_core.data.frames import FrameRange
from dmt_core.data.video import ImageFolder

DATA = Path(__file__).resolve().parents[2] / "shared/data"
RENDERS = ("Fox_Walk", "Fox_Run", "Fox_Survey", "Fox_Survey_long")
BADJA = (("dog", "badja_dog_480p.npz"), ("horsejump-high", "badja_horsejump-high_480p.npz"))
TRACKERS = ("lk", "flow")


def score(predicted, truth: np.ndarray, truth_visible: np.ndarray) -> dict[str, float]:
    error = np.linalg.norm(predicted.positions - truth, axis=-1)
    seen = error[truth_visible]
    return {
        "delta_avg": round(float(np.mean([np.mean(seen < t) for t in (1, 2, 4, 8, 16)])), 4),
        "median_error_px": round(float(np.median(seen)), 3),
        "occlusion_accuracy": round(float(np.mean(predicted.visible == truth_visible)), 4),
        "points": int(truth.shape[1]),
        "frames": int(truth.shape[0]),
    }


def render_accuracy(tracker: str) -> dict[str, dict[str, float]]:
    rows = {}
    for name in RENDERS:
        folder = DATA / "render3d" / name
        with np.load(folder / "tracks.npz", allow_pickle=False) as data:
            truth, visible, fps = data["positions"] - 0.5, data["visible"], float(data["fps"])
        ids = np.flatnonzero(visible[0])
        queries = np.column_stack([np.zeros(len(ids)), truth[0, ids]]).astype(np.float32)
        start = time.perf_counter()
        tracks = get_plugin("tracker", tracker).track(
            Video.open(folder / "frames", fps=fps), queries=queries
        )
        rows[name] = score(tracks, truth[:, ids], visible[:, ids])
        rows[name]["seconds"] = round(time.perf_counter() - start, 2)
    return rows


def joint_accuracy(tracker: str) -> dict[str, dict[str, float]]:
    rows = {}
    for sequence, file in BADJA:
        with np.load(DATA / "tracks" / file, allow_pickle=False) as data:
            points, occluded, frames = data["points"], data["occluded"], data["frame_indices"]
        points = points - 0.5
        first = frames[0]
        usable = ~occluded[:, 0] & np.isfinite(points[:, 0]).all(-1)
        queries = np.column_stack([np.full(usable.sum(), first), points[usable, 0]]).astype(
            np.float32
        )
        video = Video.open(DATA / "davis" / sequence / "frames", fps=24)
        tracks = get_plugin("tracker", tracker).track(video, queries=queries)
        predicted = tracks.positions[frames][:, :]  # (K, n, 2)
        truth = points[usable].transpose(1, 0, 2)
        truth_visible = ~occluded[usable].T & np.isfinite(truth).all(-1)

        class Picked:
            positions = predicted
            visible = tracks.visible[frames]

        rows[sequence] = score(Picked, np.nan_to_num(truth), truth_visible)
        rows[sequence]["pck_0.2"] = round(pck(predicted, truth, truth_visible, sequence, frames), 4)
    return rows


def pck(predicted, truth, truth_visible, sequence: str, frames) -> float:
    """BADJA's PCK: the share of visible joints within 0.2 x sqrt(object area) of the truth, the
    area from the DAVIS mask of the annotated frame."""
    masks = get_plugin("masker", "files", folder=str(DATA / "davis" / sequence / "masks"))
    video = Video.open(DATA / "davis" / sequence / "frames", fps=24)
    areas = masks.masks(video).reshape(len(video), -1).sum(1)[frames]  # (K,)
    error = np.linalg.norm(predicted - truth, axis=-1)  # (K, n)
    limit = 0.2 * np.sqrt(areas)[:, None]
    return float(
        (error[truth_visible] <= np.broadcast_to(limit, error.shape)[truth_visible]).mean()
    )


class LoopedFolder(ImageFolder):
    """An image folder played forwards and backwards until it has ``length`` frames."""

    def __init__(self, path: Path, length: int, fps: float) -> None:
        super().__init__(path, fps)
        self._length = length
        cycle = list(range(super().num_frames)) + list(range(super().num_frames - 2, 0, -1))
        self._order = [cycle[i % len(cycle)] for i in range(length)]

    @property
    def num_frames(self) -> int:
        return self._length

    def frame(self, index: int) -> np.ndarray:
        return super().frame(self._order[self._check_index(index)])


def memory_child(frames: int, tracker: str, points: int) -> None:
    import resource

    video = LoopedFolder(DATA / "render3d/Fox_Survey_long/frames", frames, 30.0)
    start = time.perf_counter()
    get_plugin("tracker", tracker, points=points, seed_frames=1).track(video)
    print(
        json.dumps(
            {
                "frames": frames,
                "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
                "seconds": round(time.perf_counter() - start, 1),
            }
        )
    )


def memory(tracker: str, points: int = 2000) -> dict[str, object]:
    runs = {}
    for frames in (100, 800):
        out = subprocess.run(
            [sys.executable, __file__, "--memory-child", str(frames), tracker, str(points)],
            capture_output=True,
            text=True,
            check=True,
        )
        runs[frames] = json.loads(out.stdout.strip().splitlines()[-1])
    # The track arrays themselves (float32 positions + bool visibility) must grow; report the
    # ratio with and without them.
    arrays = {f: f * points * 9 / 2**20 for f in runs}
    return {
        "points": points,
        "runs": runs,
        "track_arrays_mib": {f: round(v, 1) for f, v in arrays.items()},
        "ratio_800_to_100": round(runs[800]["peak_rss_mib"] / runs[100]["peak_rss_mib"], 3),
        "ratio_800_to_100_without_track_arrays": round(
            (runs[800]["peak_rss_mib"] - arrays[800]) / (runs[100]["peak_rss_mib"] - arrays[100]), 3
        ),
    }


def speed(tracker: str, points: int, frames: int = 30) -> dict[str, float]:
    import cv2

    from dmt_plugins.trackers.common import normalise_contrast

    folder = DATA / "davis/dog/frames"
    video = Video.open(folder, fps=24)
    plugin = get_plugin("tracker", tracker, points=points, seed_frames=1)
    start = time.perf_counter()
    tracks = plugin.track(video, FrameRange(0, frames))
    ours = time.perf_counter() - start
    # The bare loop: the same OpenCV calls on the same frames, nothing else. All queries start
    # on frame 0, so the tracker's backward sweep has nothing to do: one sweep here too.
    grey = [
        normalise_contrast(cv2.cvtColor(video.frame(i), cv2.COLOR_RGB2GRAY)) for i in range(frames)
    ]
    queries = tracks.positions[0][tracks.visible[0]].reshape(-1, 1, 2).astype(np.float32)
    start = time.perf_counter()
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM)
    for a, b in itertools.pairwise(grey):
        if tracker == "lk":
            settings = {"winSize": (15, 15), "maxLevel": 5}
            moved, _, _ = cv2.calcOpticalFlowPyrLK(a, b, queries, None, **settings)
            cv2.calcOpticalFlowPyrLK(b, a, moved, None, **settings)
        else:
            dis.calc(a, b, None)
            dis.calc(b, a, None)
    bare = time.perf_counter() - start
    return {
        "points": points,
        "frames": frames,
        "fps": round(frames / ours, 2),
        "bare_loop_fps": round(frames / bare, 2),
        "overhead_ratio": round(ours / bare, 2),
        "note": "the bare loop gets decoded, normalised frames; ours decodes, normalises, "
        "samples queries, checks and carries lost points",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parts", default="accuracy,memory,speed")
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/tracking.json"))
    parser.add_argument("--memory-child", nargs=3, metavar=("FRAMES", "TRACKER", "POINTS"))
    args = parser.parse_args()
    if args.memory_child:
        frames, tracker, points = args.memory_child
        memory_child(int(frames), tracker, int(points))
        return
    parts = set(args.parts.split(","))
    result: dict[str, object] = {"benchmark": "tracking"}
    for tracker in TRACKERS:
        entry: dict[str, object] = {}
        if "accuracy" in parts:
            entry["renders"] = render_accuracy(tracker)
            entry["badja_joints"] = joint_accuracy(tracker)
        if "memory" in parts:
            entry["memory"] = memory(tracker)
        if "speed" in parts:
            entry["speed"] = [speed(tracker, n) for n in (2000, 10000)]
        result[tracker] = entry
        print(json.dumps({tracker: entry}))
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
