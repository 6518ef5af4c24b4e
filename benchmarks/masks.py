"""Mask propagation measured as DAVIS does: region similarity J (IoU) and boundary F, mean over
frames, from frame 0's mask only, on the DAVIS dev clips in ../shared/data; and the sketches
made from propagated masks against those made from the ground-truth masks (``--sketch``).

    python benchmarks/masks.py [--clips A,B] [--corrections] [--sketch] [--auto] [--auto-sketch]
        [--no-propagate] [--output F]

Clips: every DAVIS clip in ../shared/data/davis (``--clips`` for some). Frame 0 (the given mask)
is not scored. ``--corrections`` measures what keyframes buy with a simulated user, as DAVIS's
interactive benchmark does: after each propagation the frame with the lowest J gets its true
mask as a keyframe and the clip is propagated again; mean J (every frame but 0, keyframes
included) after 1, 2, 3 and 5 keyframes. ``--clicks`` runs the interactive protocol on frame 0:
the object's true box, then up to five clicks, each deepest in the larger of the largest missed
and the largest false region of the mask so far (+ on missed, - on false): J after 0, 1, 2, 3
and 5 clicks, the clicks whose own pixel ended on the wrong side, the clicks that lowered J;
``--click-grid`` runs it per click-region setting and chooses one leave-one-out;
``--click-answer`` says how a click is answered (:data:`CLICK_ANSWERS`: ``local``, what
``--box --point`` does, by default; ``segment``, ``edit``, ``first``).
``--select`` scores frame 0's mask from the object's
box alone (the masker ``select``) and from the box and two simulated clicks (one deepest in the
largest missed region, one in the largest false one). F follows the DAVIS definition: boundary
pixels matched within 0.008 x the image diagonal, F = 2PR / (P + R). ``--sketch`` runs ``dmt
run`` four times per clip: (a) ``--masks`` ground truth, (b) ``--mask`` frame 0's only, (c)
``--box`` and two simulated clicks as ``--select``, (d) no mask (same seed and settings: frames
0:24, 128 px, 60 iterations, 16 strokes) and scores each with ``dmt eval`` against the ground-
truth masks: edge chamfer and encoder similarity, and the ratios of (b)-(d) to (a). ``--auto``
scores the default ``auto`` masker (no mask given) and ``none`` against the ground-truth masks
on the DAVIS clips and the Fox renders: mean J, and which masker ``auto`` chose. ``--auto-
sketch`` sketches each of those clips with no mask (``auto``) and with ``--masker none`` (same
settings as ``--sketch``) and scores both with ``dmt eval`` against the ground-truth masks: edge
precision (the share of ink near the object's edges; target: ``auto`` above ``none`` on every
clip).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
from claims import dmt  # the benchmarks' one way to run a dmt command (benchmarks/ is on the path)

from dmt_core import FrameRange, Video, get_plugin

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
#: The DAVIS dev clips: every folder of ../shared/data/davis with frames and masks.
CLIPS = tuple(
    sorted(p.name for p in (DATA / "davis").iterdir() if (p / "frames").is_dir())
    if (DATA / "davis").is_dir()
    else ()
)


def region_j(found: np.ndarray, truth: np.ndarray) -> float:
    union = (found | truth).sum()
    return 1.0 if union == 0 else float((found & truth).sum() / union)


def boundary(mask: np.ndarray) -> np.ndarray:
    import cv2

    eroded = cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8))
    return mask & ~(eroded > 0)


def boundary_f(found: np.ndarray, truth: np.ndarray) -> float:
    import cv2

    radius = int(np.ceil(0.008 * np.hypot(*found.shape)))
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
    edge_found, edge_truth = boundary(found), boundary(truth)
    if not edge_found.any() and not edge_truth.any():
        return 1.0
    if not edge_found.any() or not edge_truth.any():
        return 0.0
    near_truth = cv2.dilate(edge_truth.astype(np.uint8), disc) > 0
    near_found = cv2.dilate(edge_found.astype(np.uint8), disc) > 0
    precision = (edge_found & near_truth).sum() / edge_found.sum()
    recall = (edge_truth & near_found).sum() / edge_truth.sum()
    return 0.0 if precision + recall == 0 else float(2 * precision * recall / (precision + recall))


def video_and_truth(name: str, frames: FrameRange | None = None) -> tuple[Video, np.ndarray]:
    """A DAVIS clip or a render (:func:`clip_folders`) at 24 fps and its true masks of
    ``frames`` (all of them by default)."""
    folder, masks = clip_folders(name)
    video = Video.open(folder, fps=24)
    truth = get_plugin("masker", "files", folder=str(masks))
    return video, truth.masks(video) if frames is None else truth.masks(video, frames)


def measure(clip: str) -> dict:
    video, truth = video_and_truth(clip)
    first = clip_folders(clip)[1] / "00000.png"
    start = time.perf_counter()
    found = get_plugin("masker", "propagate", first=str(first)).masks(video)
    seconds = time.perf_counter() - start
    j = [region_j(f, t) for f, t in zip(found[1:], truth[1:], strict=True)]
    f = [boundary_f(a, b) for a, b in zip(found[1:], truth[1:], strict=True)]
    last_third = j[-(len(j) // 3) :]
    return {
        "clip": clip,
        "frames": len(video),
        "J": round(float(np.mean(j)), 4),
        "F": round(float(np.mean(f)), 4),
        "J_last_third": round(float(np.mean(last_third)), 4),
        "seconds_per_frame": round(seconds / len(video), 3),
    }


def corrections(clip: str, counts: tuple[int, ...] = (1, 2, 3, 5)) -> dict:
    """Mean J after each number of keyframes in ``counts``, a simulated user adding the true
    mask of the worst frame after each propagation."""
    import shutil

    video, truth = video_and_truth(clip)
    masks = clip_folders(clip)[1]
    names = sorted(p.name for p in masks.iterdir())
    scores, chosen = {}, [0]
    with tempfile.TemporaryDirectory() as scratch:
        keys = Path(scratch)
        for count in range(1, max(counts) + 1):
            for frame in chosen[len(list(keys.iterdir())) :]:
                shutil.copy(masks / names[frame], keys / f"{frame:05d}.png")
            found = get_plugin("masker", "propagate", folder=str(keys)).masks(video)
            j = np.array([region_j(f, t) for f, t in zip(found, truth, strict=True)])
            if count in counts:
                scores[str(count)] = round(float(j[1:].mean()), 4)
            j[chosen] = np.inf  # a keyframe is not corrected twice
            chosen.append(int(np.argmin(j)))
    return {
        "clip": clip,
        "frames": len(video),
        "J_after_keyframes": scores,
        "keyframes": chosen[: max(counts)],
    }


def largest_region_point(region: np.ndarray) -> tuple[int, int] | None:
    """(x, y) deepest inside the largest connected part of ``region`` (where a user would
    click on it), or None when it is empty."""
    import cv2

    count, labels, stats, _ = cv2.connectedComponentsWithStats(region.astype(np.uint8), 8)
    if count < 2:
        return None
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    depth = cv2.distanceTransform((labels == largest).astype(np.uint8), cv2.DIST_L2, 5)
    y, x = np.unravel_index(int(np.argmax(depth)), depth.shape)
    return int(x), int(y)


def first_frame_and_box(clip: str) -> tuple[np.ndarray, np.ndarray, str]:
    """A DAVIS clip's frame 0 (H, W, 3), its true mask (H, W) and that mask's box as --box
    writes it."""
    video, first = video_and_truth(clip, FrameRange(0, 1))
    truth = first[0]
    ys, xs = np.nonzero(truth)
    return video.frame(0), truth, f"{xs.min()},{ys.min()},{xs.max() + 1},{ys.max() + 1}"


def selection(clip: str) -> dict:
    """J of frame 0's mask from the object's box alone, and from the box plus two simulated
    clicks: one deepest in the largest missed region, one in the largest false region (each
    where the box-only mask has one)."""
    from dmt_plugins.maskers.select import parse_selection, segment

    frame, truth, box = first_frame_and_box(clip)
    alone = segment(frame, parse_selection(box, ""))
    clicks = []
    missed, false = largest_region_point(truth & ~alone), largest_region_point(alone & ~truth)
    clicks += [f"+{missed[0]},{missed[1]}"] if missed else []
    clicks += [f"-{false[0]},{false[1]}"] if false else []
    clicked = segment(frame, parse_selection(box, " ".join(clicks)))
    return {
        "clip": clip,
        "box": box,
        "clicks": clicks,
        "J_box": round(region_j(alone, truth), 4),
        "J_box_2_clicks": round(region_j(clicked, truth), 4),
    }


def next_click(mask: np.ndarray, truth: np.ndarray) -> str | None:
    """The click a user makes next (the DAVIS interactive protocol): deepest inside the larger
    of the largest missed region (a + click) and the largest false one (a - click)."""
    import cv2

    best = None
    for sign, region in (("+", truth & ~mask), ("-", mask & ~truth)):
        count, _, stats, _ = cv2.connectedComponentsWithStats(region.astype(np.uint8), 8)
        if count < 2:
            continue
        area = int(stats[1:, cv2.CC_STAT_AREA].max())
        if best is None or area > best[0]:
            best = (area, sign, largest_region_point(region))
    return None if best is None else f"{best[1]}{best[2][0]},{best[2][1]}"


#: How a click is answered in the protocol: ``local`` (the frame segmented again from the box
#: and every click so far, only the changes touching the click taken: what ``--box --point``
#: does), ``segment`` (segmented again, every change taken), ``edit`` (the click's region joins
#: or leaves the mask as it stands, what the studio's corrections do), ``first`` (the first
#: click segments again, the later ones edit).
CLICK_ANSWERS = ("local", "segment", "edit", "first")


def click_protocol(
    clip: str, counts: tuple[int, ...] = (1, 2, 3, 5), answer: str = "local"
) -> dict:
    """J of frame 0's mask from the object's box, then after each simulated click (placed by
    :func:`next_click` on the mask the clicks so far give, answered as ``answer`` of
    :data:`CLICK_ANSWERS` says); whether each click's own pixel ends on its side, and how many
    clicks lowered J."""
    from dmt_plugins.maskers.select import (
        answered_click,
        edited_by_clicks,
        parse_selection,
        segment,
    )

    frame, truth, box = first_frame_and_box(clip)
    mask = segment(frame, parse_selection(box, ""))
    scores, clicks, unbound, falls = [region_j(mask, truth)], [], 0, 0
    for _ in range(max(counts)):
        click = next_click(mask, truth)
        if click is None:
            break
        clicks.append(click)
        before = parse_selection(box, " ".join(clicks[:-1]))
        chosen = parse_selection(box, " ".join(clicks))
        if answer == "local":
            mask = answered_click(frame, mask, before, chosen)
        elif answer == "segment" or (answer == "first" and len(clicks) == 1):
            mask = segment(frame, chosen)
        else:
            mask = edited_by_clicks(frame, mask, chosen)
        x, y = map(int, click[1:].split(","))
        unbound += int(mask[y, x] != (click[0] == "+"))
        falls += int(region_j(mask, truth) < scores[-1] - 1e-4)
        scores.append(region_j(mask, truth))
    scores += [scores[-1]] * (max(counts) + 1 - len(scores))  # a perfect mask needs no more
    return {
        "clip": clip,
        "box": box,
        "clicks": clicks,
        "unbound": unbound,
        "falls": falls,
        "J": {str(n): round(scores[n], 4) for n in (0, *counts)},
    }


def selection_propagated(clip: str, clicks: int = 3) -> dict:
    """Mean J over the clip (frame 0 not scored) of the ``select`` masker's masks from the
    object's box and the first ``clicks`` clicks of :func:`click_protocol`, propagated."""
    video, truth = video_and_truth(clip)
    protocol = click_protocol(clip, counts=(clicks,))
    points = " ".join(protocol["clicks"][:clicks])
    found = get_plugin("masker", "select", box=protocol["box"], points=points).masks(video)
    j = [region_j(f, t) for f, t in zip(found[1:], truth[1:], strict=True)]
    return {
        "clip": clip,
        "box": protocol["box"],
        "clicks": protocol["clicks"][:clicks],
        "J_frame_0": protocol["J"][str(clicks)],
        "J": round(float(np.mean(j)), 4),
        "J_min": round(float(np.min(j)), 4),
    }


#: (reach share of the box, edge cost) of the click regions tried by ``--click-grid``; reach 0:
#: a click says only its disc.
CLICK_GRID = ((0.0, 1.0), (0.15, 1.0), (0.3, 1.0), (0.3, 0.5), (0.3, 2.0))


def click_grid(clips: tuple[str, ...]) -> dict:
    """The click protocol per setting of :data:`CLICK_GRID`, and the setting chosen
    leave-one-out: for each clip, the best mean J over 1, 2, 3 and 5 clicks on the others,
    scored on it."""
    import dmt_plugins.maskers.click_regions as regions
    import dmt_plugins.maskers.select as select

    runs = {}
    for reach, cost in CLICK_GRID:
        select.CLICK_REACH, regions.EDGE_COST = reach, cost
        runs[f"{reach}/{cost}"] = {clip: click_protocol(clip) for clip in clips}
        print(
            json.dumps(
                {
                    "setting": f"{reach}/{cost}",
                    **{
                        n: round(
                            float(np.mean([r["J"][n] for r in runs[f"{reach}/{cost}"].values()])), 4
                        )
                        for n in ("0", "1", "2", "3", "5")
                    },
                }
            ),
            flush=True,
        )

    def merit(setting: str, among: list[str]) -> float:
        return float(np.mean([runs[setting][c]["J"][n] for c in among for n in "1235"]))

    held_out = []
    for clip in clips:
        others = [c for c in clips if c != clip]
        best = max(runs, key=lambda setting: merit(setting, others))
        held_out.append({"clip": clip, "setting": best, **runs[best][clip]})
    return {
        "settings": {k: list(v.values()) for k, v in runs.items()},
        "held_out": held_out,
        "mean_J_held_out": {
            n: round(float(np.mean([r["J"][n] for r in held_out])), 4)
            for n in ("0", "1", "2", "3", "5")
        },
        "unbound": sum(r["unbound"] for r in held_out),
        "falls": sum(r["falls"] for r in held_out),
    }


RENDERS = ("Fox_Walk", "Fox_Run", "Fox_Survey")


def clip_folders(name: str) -> tuple[Path, Path]:
    """The frames and ground-truth masks folders of a DAVIS clip or a render."""
    folder = DATA / "davis" / name if name in CLIPS else DATA / "render3d" / name
    return folder / "frames", folder / ("masks" if name in CLIPS else "mask")


def automatic(name: str) -> dict:
    """J of the ``auto`` masker's and of ``none``'s masks against the ground truth."""
    import logging

    from dmt_core.notes import collect_notes

    video, truth = video_and_truth(name)
    logging.getLogger("dmt").setLevel(logging.INFO)
    with collect_notes() as notes:
        found = get_plugin("masker", "auto").masks(video)
    chose = next(n["message"] for n in notes if "chose" in n["message"])
    j_auto = np.mean([region_j(f, t) for f, t in zip(found, truth, strict=True)])
    j_none = np.mean([region_j(np.ones_like(t), t) for t in truth])
    return {
        "clip": name,
        "chose": chose.split("'")[3],
        "J_auto": round(float(j_auto), 4),
        "J_none": round(float(j_none), 4),
    }


SKETCH = ["--frames", "0:24", "--size", 128, "--iterations", 60, "--strokes", 16, "-q"]


def sketch_scored(name: str, label: str, masks: list, scratch: Path) -> dict:
    """``dmt eval`` (against the ground-truth masks) of the sketch ``dmt run`` makes of clip
    ``name`` with the mask arguments ``masks``."""
    frames, truth = clip_folders(name)
    out = scratch / f"{name}-{label}"
    dmt("run", frames, "--fps", 24, *masks, "-o", out, *SKETCH)
    scored = dmt(
        "eval", out / "animation.dmt", "--video", frames, "--fps", 24, "--masks", truth, "--json"
    )
    return json.loads(scored)


def sketch_pair(clip: str, scratch: Path) -> dict:
    """The sketches of ``clip`` from (a) its true masks, (b) frame 0's mask propagated, (c) its
    box and two simulated clicks (as :func:`selection`), (d) no mask (``auto``), each scored
    against the true masks; ratios of (b)-(d) to (a)."""
    truth = clip_folders(clip)[1]
    picked = selection(clip)
    clicks = [part for click in picked["clicks"] for part in ("--point", click)]
    scores = {
        label: sketch_scored(clip, label, masks, scratch)
        for label, masks in (
            ("truth", ["--masks", truth]),
            ("propagated", ["--mask", truth / "00000.png"]),
            ("box_2_clicks", ["--box", picked["box"], *clicks]),
            ("none_given", []),
        )
    }
    keys = ("edge_chamfer", "encoder_similarity")
    ratio = {
        label: {key: round(scores[label][key] / scores["truth"][key], 4) for key in keys}
        for label in scores
        if label != "truth"
    }
    shown = ("edge_chamfer", "edge_precision", "encoder_similarity")
    return {
        "clip": clip,
        "ratio": ratio,
        **{label: {k: scores[label][k] for k in shown} for label in scores},
    }


def auto_sketch(name: str, scratch: Path) -> dict:
    """Edge precision of the sketches with no mask (``auto``) and with ``--masker none``."""
    precision = {
        label: sketch_scored(name, label, masks, scratch)["edge_precision"]
        for label, masks in (("auto", []), ("none", ["--masker", "none"]))
    }
    return {
        "clip": name,
        **{f"edge_precision_{k}": round(v, 4) for k, v in precision.items()},
        "auto_better": precision["auto"] > precision["none"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=Path("benchmarks/results/masks.json"))
    parser.add_argument("--sketch", action="store_true", help="also compare the sketches")
    parser.add_argument("--auto", action="store_true", help="also score the automatic masker")
    parser.add_argument(
        "--auto-sketch", action="store_true", help="also compare sketches from auto and none"
    )
    parser.add_argument("--no-propagate", action="store_true", help="skip the propagation table")
    parser.add_argument("--corrections", action="store_true", help="also count corrections")
    parser.add_argument("--select", action="store_true", help="also score box (+ clicks) masks")
    parser.add_argument("--clicks", action="store_true", help="also run the click protocol")
    parser.add_argument(
        "--select-propagated", action="store_true", help="also propagate box + 3 clicks"
    )
    parser.add_argument("--click-grid", action="store_true", help="... per click-region setting")
    parser.add_argument(
        "--click-answer",
        choices=CLICK_ANSWERS,
        default="local",
        help="how the click protocol answers a click",
    )
    parser.add_argument("--clips", default="", help="these DAVIS clips only (comma-separated)")
    args = parser.parse_args()
    clips = tuple(args.clips.split(",")) if args.clips else CLIPS
    result: dict = {"benchmark": "masks"}
    if not args.no_propagate:
        rows = [measure(clip) for clip in clips]
        for row in rows:
            print(json.dumps(row), flush=True)
        result["propagate"] = {
            "masker": "propagate (from frame 0's mask)",
            "clips": rows,
            "mean_J": round(float(np.mean([r["J"] for r in rows])), 4),
            "mean_F": round(float(np.mean([r["F"] for r in rows])), 4),
        }
    if args.select:
        rows = []
        for clip in clips:
            rows.append(selection(clip))
            print(json.dumps(rows[-1]), flush=True)
        result["select"] = {
            "clips": rows,
            **{
                f"mean_{k}": round(float(np.mean([r[k] for r in rows])), 4)
                for k in ("J_box", "J_box_2_clicks")
            },
        }
    if args.clicks:
        rows = []
        for clip in clips:
            rows.append(click_protocol(clip, answer=args.click_answer))
            print(json.dumps(rows[-1]), flush=True)
        result["clicks"] = {
            "answer": args.click_answer,
            "clips": rows,
            "mean_J": {
                n: round(float(np.mean([r["J"][n] for r in rows])), 4) for n in rows[0]["J"]
            },
            "unbound": sum(r["unbound"] for r in rows),
            "falls": sum(r["falls"] for r in rows),
            "clicks": sum(len(r["clicks"]) for r in rows),
        }
    if args.select_propagated:
        rows = []
        for clip in clips:
            rows.append(selection_propagated(clip))
            print(json.dumps(rows[-1]), flush=True)
        result["select_propagated"] = {
            "clips": rows,
            "mean_J": round(float(np.mean([r["J"] for r in rows])), 4),
        }
    if args.click_grid:
        result["click_grid"] = click_grid(clips)
    if args.corrections:
        rows = []
        for clip in clips:
            rows.append(corrections(clip))
            print(json.dumps(rows[-1]), flush=True)
        means = {
            count: round(float(np.mean([r["J_after_keyframes"][count] for r in rows])), 4)
            for count in rows[0]["J_after_keyframes"]
        }
        result["corrections"] = {"clips": rows, "mean_J_after_keyframes": means}
    if args.sketch:
        pairs = []
        with tempfile.TemporaryDirectory() as scratch:
            for clip in clips:
                pairs.append(sketch_pair(clip, Path(scratch)))
                print(json.dumps(pairs[-1]), flush=True)
        result["sketch"] = {"settings": list(map(str, SKETCH)), "clips": pairs}
    if args.auto:
        rows = [automatic(name) for name in (*clips, *RENDERS)]
        means = {
            f"mean_{k}": round(float(np.mean([r[k] for r in rows])), 4)
            for k in ("J_auto", "J_none")
        }
        result["auto"] = {"clips": rows, **means}
    if args.auto_sketch:
        with tempfile.TemporaryDirectory() as scratch:
            rows = [auto_sketch(name, Path(scratch)) for name in (*clips, *RENDERS)]
        better = all(r["auto_better"] for r in rows)
        result["auto_sketch"] = {
            "settings": list(map(str, SKETCH)),
            "clips": rows,
            "auto_better_on_all": better,
        }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
