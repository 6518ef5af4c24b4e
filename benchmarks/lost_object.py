"""Masks that lose a small or fast object, and the checks that see it (issue 52).

    python benchmarks/lost_object.py propagate [--clips A,B] [--variant NAME] [-O KEY=VALUE]
    python benchmarks/lost_object.py checks [--clips A,B] [--variant NAME]

``propagate``: on every DAVIS dev clip, frame 0's selection as a user makes it (the object's true
box and three simulated clicks, ``masks.click_protocol``), propagated over the clip by the
``select`` masker (``-O`` sets a ``propagate`` option, e.g. ``reach=0``); per frame J against the
true masks; mean J per clip and over the clips. The masks are kept in
``benchmarks/results/lost_object/VARIANT/CLIP.npz`` for ``checks``.

``checks``: the mask checks of :mod:`dmt_core.pipeline.canvas.mask_checks` on those masks and on the
clip's true masks, each with the ``lk`` tracks ``dmt run`` seeds on them: per check, the frames
it flags; recall and precision of flagging the frames of J < 0.5; the clips and frames flagged
on their true masks (each a false alarm).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from masks import CLIPS, click_protocol, region_j, video_and_truth

from dmt_core import get_plugin

RESULTS = Path("benchmarks/results/lost_object")
#: A frame whose mask has J under this has lost the object (what the checks must flag).
LOST_J = 0.5


def cached(variant: str, clip: str) -> Path:
    return RESULTS / variant / f"{clip}.npz"


def propagate(clip: str, variant: str, options: dict) -> dict:
    """Box + 3 clicks on frame 0, propagated by ``select``; per-frame J, masks cached."""
    video, truth = video_and_truth(clip)
    protocol = click_protocol(clip, counts=(3,))
    points = " ".join(protocol["clicks"][:3])
    masker = get_plugin("masker", "select", box=protocol["box"], points=points)
    start = time.perf_counter()
    if options:
        from dmt_plugins.maskers import propagate as module

        found = propagate_with(module, masker, video, options)
    else:
        found = masker.masks(video)
    seconds = time.perf_counter() - start
    j = np.array([region_j(f, t) for f, t in zip(found, truth, strict=True)])
    path = cached(variant, clip)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, masks=np.packbits(found, axis=-1), shape=found.shape, j=j)
    return {
        "clip": clip,
        "frames": len(video),
        "J": round(float(j[1:].mean()), 4),
        "J_min_frame": round(float(j[1:].min()), 4),
        "lost_frames": int((j[1:] < LOST_J).sum()),
        "seconds_per_frame": round(seconds / len(video), 3),
    }


def propagate_with(module, masker, video, options: dict) -> np.ndarray:
    """``masker``'s masks with the ``propagate`` masker built with ``options``."""
    original = module.PropagatingMasker.__init__

    def init(self, chosen=None):
        original(self, chosen or module.PropagateOptions(**options))

    module.PropagatingMasker.__init__ = init
    try:
        return masker.masks(video)
    finally:
        module.PropagatingMasker.__init__ = original


def load(variant: str, clip: str) -> tuple[np.ndarray, np.ndarray]:
    """The cached (T, H, W) masks of ``clip`` and their (T,) J."""
    with np.load(cached(variant, clip)) as data:
        shape = tuple(data["shape"])
        masks = np.unpackbits(data["masks"], axis=-1, count=shape[-1]).astype(bool)
        return masks, data["j"]


def frame_features(video, masks: np.ndarray, reference: int = 0) -> dict:
    """Per frame of ``masks`` (T, H, W): what the candidate checks look at, with the lk tracks
    ``dmt run`` seeds on them; ``reference`` is the trusted frame."""
    import cv2

    from dmt_core.pipeline.canvas.mask_checks import track_support
    from dmt_plugins.maskers.appearance import RING, ColourModel

    frames = len(masks)
    areas = masks.reshape(frames, -1).sum(1).astype(float)
    colours = ColourModel.learn(video.frame(reference), masks[reference])
    coarse_ref = colour_histogram(video.frame(reference), masks[reference])
    contrast = np.full(frames, np.nan)
    likeness = np.full(frames, np.nan)
    thickness = np.full(frames, np.nan)
    centre = np.full((frames, 2), np.nan)
    for t, mask in enumerate(masks):
        if not mask.any():
            continue
        image = video.frame(t)
        objectness = colours.objectness(image)
        width = max(2, round(RING * np.sqrt(mask.sum())))
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * width + 1, 2 * width + 1))
        ring = (cv2.dilate(mask.astype(np.uint8), disc) > 0) & ~mask
        contrast[t] = objectness[mask].mean() - (objectness[ring].mean() if ring.any() else 0)
        likeness[t] = np.sqrt(colour_histogram(image, mask) * coarse_ref).sum()
        depth = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 3)
        thickness[t] = 2 * depth[mask].mean() / np.sqrt(mask.sum())
        ys, xs = np.nonzero(mask)
        centre[t] = xs.mean(), ys.mean()
    tracker = get_plugin("tracker", "lk")
    tracks = tracker.track(video, masks=masks)
    positions, visible = tracks.video_positions(np.arange(frames), video.size)
    support = track_support(masks, positions, visible)
    return {
        "areas": areas,
        "contrast": contrast,
        "likeness": likeness,
        "thickness": thickness,
        "centre": centre,
        "support": support,
        "positions": positions.astype(np.float32),
        "visible": visible,
    }


def colour_histogram(image: np.ndarray, mask: np.ndarray, levels: int = 8) -> np.ndarray:
    """The normalised RGB histogram (levels**3,) of ``image``'s pixels inside ``mask``."""
    q = image.astype(np.int32) * levels // 256
    bins = (q[..., 0] * levels + q[..., 1]) * levels + q[..., 2]
    counts = np.bincount(bins[mask], minlength=levels**3).astype(float)
    return counts / max(1.0, counts.sum())


def features(clip: str, variant: str) -> None:
    """The features of the found and the true masks of ``clip``, cached."""
    video, truth = video_and_truth(clip)
    found, j = load(variant, clip)
    for label, masks in (("found", found), ("truth", truth)):
        out = RESULTS / variant / f"{clip}.{label}.features.npz"
        if out.exists():
            continue
        values = frame_features(video, masks)
        np.savez_compressed(out, j=j, **values)
        print(clip, label, "done", flush=True)


def load_features(variant: str, clip: str, label: str) -> dict:
    with np.load(RESULTS / variant / f"{clip}.{label}.features.npz") as data:
        return {k: data[k] for k in data.files}


def candidate_scores(values: dict) -> dict[str, np.ndarray]:
    """Per frame, each candidate check's score: low means lost (frame 0 is the reference)."""
    areas = values["areas"]
    base_area = max(areas[0], 1.0)
    size = np.sqrt(np.maximum(areas, 1.0))
    step = np.zeros(len(areas))
    step[1:] = np.linalg.norm(np.diff(values["centre"], axis=0), axis=1) / size[:-1]
    with np.errstate(invalid="ignore", divide="ignore"):
        return {
            "area": np.minimum(areas / base_area, base_area / np.maximum(areas, 1.0)),
            "support": np.nan_to_num(values["support"], nan=1.0),
            "contrast": values["contrast"] / values["contrast"][0],
            "likeness": values["likeness"],
            "thickness": values["thickness"] / values["thickness"][0],
            "jump": -np.nan_to_num(step, nan=10.0),
        }


def flagged(scores: dict[str, np.ndarray], thresholds: dict[str, float]) -> np.ndarray:
    flags = np.zeros(len(next(iter(scores.values()))), bool)
    for name, limit in thresholds.items():
        flags |= np.nan_to_num(scores[name], nan=-np.inf) < limit
    flags[0] = False
    return flags


GRID = {
    "area": (None, 0.3, 0.4, 0.5),
    "support": (None, 0.2, 0.3, 0.4, 0.5),
    "contrast": (None, 0.2, 0.3, 0.4, 0.5, 0.6),
    "likeness": (None, 0.3, 0.4, 0.5, 0.6, 0.7),
    "thickness": (None, 0.3, 0.4, 0.5, 0.6),
    "jump": (None, -1.0, -0.75, -0.5, -0.3),
}


def per_clip_counts(data: dict, clips, thresholds: dict) -> np.ndarray:
    """(clips, 4) per clip: true positives, frames flagged, frames lost, frames flagged on its
    true masks (each a false alarm)."""
    rows = []
    for clip in clips:
        found, truth = data[clip]
        lost = found["j"] < LOST_J
        lost[0] = False
        flags = flagged(found["scores"], thresholds)
        false = flagged(truth["scores"], thresholds)
        rows.append(
            (int((flags & lost).sum()), int(flags.sum()), int(lost.sum()), int(false.sum()))
        )
    return np.array(rows)


def grid_counts(data: dict, clips) -> tuple[list[dict], np.ndarray]:
    """Every threshold combination of :data:`GRID` and its (combos, clips, 4) counts."""
    import itertools

    names = list(GRID)
    combos, counts = [], []
    for combo in itertools.product(*(GRID[n] for n in names)):
        thresholds = {n: v for n, v in zip(names, combo, strict=True) if v is not None}
        combos.append(thresholds)
        counts.append(per_clip_counts(data, clips, thresholds))
    return combos, np.array(counts)


def choose(combos: list[dict], counts: np.ndarray, train: np.ndarray) -> dict:
    """The thresholds with the best F1 on the ``train`` clips (a (clips,) bool) among those
    that flag no frame of their true masks."""
    hit, flags_n, lost_n, false_n = counts[:, train].sum(axis=1).T
    f1 = np.where(false_n == 0, 2 * hit / np.maximum(1, flags_n + lost_n), -1.0)
    return combos[int(np.argmax(f1))]


def checks(clips, variant: str) -> dict:
    data = {}
    for clip in clips:
        pair = []
        for label in ("found", "truth"):
            values = load_features(variant, clip, label)
            values["scores"] = candidate_scores(values)
            pair.append(values)
        data[clip] = pair
    combos, counts = grid_counts(data, clips)
    rows = []
    for k, clip in enumerate(clips):
        train = np.arange(len(clips)) != k
        thresholds = choose(combos, counts, train)
        hit, flags_n, lost_n, false_n = per_clip_counts(data, [clip], thresholds)[0].tolist()
        rows.append(
            {
                "clip": clip,
                "thresholds": thresholds,
                "hit": hit,
                "flagged": flags_n,
                "lost": lost_n,
                "false_on_truth": false_n,
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    return held_out_summary(rows)


def held_out_summary(rows: list[dict]) -> dict:
    """The held-out clips' ``rows`` (hit, flagged, lost, false_on_truth each) and their recall
    and precision of flagging the frames of J < LOST_J over all of them."""
    hit = sum(r["hit"] for r in rows)
    return {
        "held_out": rows,
        "recall": round(hit / max(1, sum(r["lost"] for r in rows)), 3),
        "precision": round(hit / max(1, sum(r["flagged"] for r in rows)), 3),
        "clips_with_false_alarms": [r["clip"] for r in rows if r["false_on_truth"]],
    }


def followed(clip: str, variant: str) -> None:
    """Per frame, the share of the points followed from frame 0 on the found and the true
    masks (:func:`dmt_core.pipeline.canvas.mask_checks.followed_support`, the lost-object check's
    evidence), cached."""
    from dmt_core.pipeline.canvas.mask_checks import followed_support

    out = RESULTS / variant / f"{clip}.followed.npz"
    if out.exists():
        return
    video, truth = video_and_truth(clip)
    found, j = load(variant, clip)
    on_found = followed_support(video, found, 0, (0,))
    on_truth = followed_support(video, truth, 0, (0,))
    np.savez_compressed(out, found=on_found, truth=on_truth, j=j)
    print(clip, "followed", flush=True)


#: Thresholds of the lost-object check tried (SUPPORTED).
SUPPORT_GRID = (0.3, 0.4, 0.5, 0.6, 0.7)


def followed_checks(clips, variant: str) -> dict:
    """Leave-one-out: per held-out clip, the SUPPORTED of :data:`SUPPORT_GRID` with the best
    F1 on the other clips among those flagging no true-mask frame; its flags on the held-out
    clip; recall and precision of flagging the frames of J < 0.5 over all held-out clips."""
    data = {}
    for clip in clips:
        with np.load(RESULTS / variant / f"{clip}.followed.npz") as loaded:
            data[clip] = {k: loaded[k] for k in loaded.files}

    def counts(clip: str, limit: float) -> tuple[int, int, int, int]:
        d = data[clip]
        lost = d["j"] < LOST_J
        flags, false = (np.nan_to_num(d[k], nan=1.0) < limit for k in ("found", "truth"))
        lost[0] = flags[0] = false[0] = False
        return int((flags & lost).sum()), int(flags.sum()), int(lost.sum()), int(false.sum())

    rows = []
    for clip in clips:
        best, best_f1 = SUPPORT_GRID[0], -1.0
        for limit in SUPPORT_GRID:
            hit, flags_n, lost_n, false_n = np.sum(
                [counts(c, limit) for c in clips if c != clip], 0
            )
            f1 = 2 * hit / max(1, flags_n + lost_n) if not false_n else -1.0
            if f1 > best_f1:
                best, best_f1 = limit, f1
        hit, flags_n, lost_n, false_n = counts(clip, best)
        rows.append(
            {
                "clip": clip,
                "supported": best,
                "hit": hit,
                "flagged": flags_n,
                "lost": lost_n,
                "false_on_truth": false_n,
                "truth_min": round(float(np.nanmin(data[clip]["truth"][1:], initial=1.0)), 3),
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    return held_out_summary(rows)


def corrections(clip: str, variant: str) -> dict:
    """J over the clip after one and two corrections (the true mask of a frame made a keyframe
    beside frame 0's selection, propagated from all), at the frames the checks propose
    (:func:`dmt_core.pipeline.canvas.mask_checks.frames_to_correct`) and at evenly spaced frames."""
    from dmt_core.pipeline.canvas.mask_checks import frames_to_correct, problems_of
    from dmt_plugins.maskers.propagate import PropagatingMasker

    video, truth = video_and_truth(clip)
    found, j = load(variant, clip)
    frames = len(found)
    problems = problems_of(found, 0, video, (0,))
    proposed = frames_to_correct(problems, 0, frames, (0,), count=2)
    even = {1: (frames // 2,), 2: (frames // 3, 2 * frames // 3)}
    row = {"clip": clip, "J": round(float(j[1:].mean()), 4), "proposed": list(proposed)}
    for label, picks in (
        ("proposed_1", proposed[:1]),
        ("proposed_2", proposed[:2]),
        ("even_1", even[1]),
        ("even_2", even[2]),
    ):
        keys = {0: found[0], **{int(f): truth[f] for f in picks}}
        masks = PropagatingMasker().from_keyframes(video, keys, 0, frames)
        score = np.mean([region_j(m, t) for m, t in zip(masks[1:], truth[1:], strict=True)])
        row[label] = round(float(score), 4)
    print(json.dumps(row), flush=True)
    return row


def sheet(clip: str, variants: list[str], out: Path, count: int = 8) -> None:
    """A contact sheet of ``count`` frames of ``clip``: the true mask's outline in green, each
    variant's found mask in its own colour (red, blue, ...), J per variant in the corner."""
    import cv2

    video, truth = video_and_truth(clip)
    found = [load(variant, clip) for variant in variants]
    picks = np.linspace(0, len(video) - 1, count).round().astype(int)
    colours = ((255, 0, 0), (0, 80, 255), (255, 0, 255))
    tiles = []
    for t in picks:
        image = video.frame(int(t)).copy()
        outline(image, truth[t], (0, 200, 0))
        for (masks, _), colour in zip(found, colours, strict=False):
            outline(image, masks[t], colour)
        label = f"{t}: " + " ".join(f"{j[t]:.2f}" for _, j in found)
        cv2.putText(image, label, (8, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.9, (0, 0, 0), 4)
        cv2.putText(image, label, (8, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.9, (255, 255, 255), 2)
        tiles.append(cv2.resize(image, (image.shape[1] // 2, image.shape[0] // 2)))
    rows = [np.concatenate(tiles[i : i + 4], axis=1) for i in range(0, len(tiles), 4)]
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), cv2.cvtColor(np.concatenate(rows, axis=0), cv2.COLOR_RGB2BGR))


def outline(image: np.ndarray, mask: np.ndarray, colour: tuple[int, int, int]) -> None:
    import cv2

    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(image, contours, -1, colour, 3)


def parsed_options(pairs: list[str]) -> dict:
    options = {}
    for pair in pairs:
        key, value = pair.split("=", 1)
        options[key] = json.loads(value)
    return options


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parts = ("propagate", "features", "checks", "followed", "corrections", "sheets")
    parser.add_argument("part", choices=parts)
    parser.add_argument("--clips", default="")
    parser.add_argument("--variant", default="now")
    parser.add_argument("-O", dest="options", action="append", default=[])
    args = parser.parse_args()
    clips = tuple(args.clips.split(",")) if args.clips else CLIPS
    if args.part == "propagate":
        rows = []
        for clip in clips:
            rows.append(propagate(clip, args.variant, parsed_options(args.options)))
            print(json.dumps(rows[-1]), flush=True)
        out = RESULTS / args.variant / "propagate.json"
        # Halves of the clips run side by side: each merges its rows into the variant's file.
        earlier = json.loads(out.read_text())["clips"] if out.exists() else []
        rows = [r for r in earlier if r["clip"] not in clips] + rows
        result = {
            "variant": args.variant,
            "options": args.options,
            "clips": rows,
            "mean_J": round(float(np.mean([r["J"] for r in rows])), 4),
            "clips_under_0.4": [r["clip"] for r in rows if r["J"] < 0.4],
        }
        out.write_text(json.dumps(result, indent=2) + "\n")
        print(json.dumps({k: v for k, v in result.items() if k != "clips"}))
    if args.part == "checks":
        result = checks(clips, args.variant)
        (RESULTS / args.variant / "checks.json").write_text(json.dumps(result, indent=2) + "\n")
        print(json.dumps({k: v for k, v in result.items() if k != "held_out"}))
    if args.part == "sheets":
        variants = args.variant.split(",")
        for clip in clips:
            sheet(clip, variants, RESULTS / "sheets" / f"{clip}.{'-'.join(variants)}.png")
    if args.part == "followed":
        for clip in clips:
            followed(clip, args.variant)
        result = followed_checks(clips, args.variant)
        (RESULTS / args.variant / "followed.json").write_text(json.dumps(result, indent=2) + "\n")
        print(json.dumps({k: v for k, v in result.items() if k != "held_out"}))
    if args.part == "corrections":
        out = RESULTS / args.variant / "corrections.json"
        earlier = json.loads(out.read_text())["clips"] if out.exists() else []
        rows = [r for r in earlier if r["clip"] not in clips]
        rows += [corrections(clip, args.variant) for clip in clips]
        keys = ("J", "proposed_1", "proposed_2", "even_1", "even_2")
        means = {k: round(float(np.mean([r[k] for r in rows])), 4) for k in keys}
        out.write_text(json.dumps({"clips": rows, "mean": means}, indent=2) + "\n")
        print(json.dumps(means))
    if args.part == "features":
        for clip in clips:
            features(clip, args.variant)


if __name__ == "__main__":
    main()
