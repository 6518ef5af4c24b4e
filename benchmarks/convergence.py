"""When is a sketch done? Fidelity and the check loss along a default run (issue 44).

``run``: each clip (the fifteen DAVIS dev clips, true masks, ``lk`` tracks) is optimised at the
defaults (plus ``--extra`` RunConfig fields; ``"decay": [start, share]`` patches a falling step
size in) for ``--iterations`` steps with the settle rule observed but never acted on: the check
loss every 25 steps (run.json ``checks``), the strokes' control points at ``TRACE_TIMES``
times every ``TRACE_EVERY`` steps (their motion, the first criterion tried), and at each of
``SCORED`` steps ``dmt eval``'s measures (edge chamfer, encoder similarity, jitter and the
shape measures, against the clip's masks). ``--variant NAME`` keeps a variant's runs apart.

``choose``: for each rule (best against best, halves, slope), window and threshold, read at
checks every ``CHECK_EVERY`` steps, the step it stops each traced run at and what stopping
there costs against the end of the full run (chamfer and similarity); chosen leave-one-out:
for each clip, the rule that stops soonest on the others while costing the fewest of them over
the tolerance, then scored on the held-out clip. Writes ``results/convergence/choice.json`` and
``curves.png``.

    python benchmarks/convergence.py run [--clips bear,...] [--jobs 2] [--iterations 900]
        [--variant NAME --extra '{"decay": [0.5, 0.1]}']
    python benchmarks/convergence.py choose [--clips ...]
    python benchmarks/convergence.py motion [--clips ...]  # the strokes' motion over 100 steps

``fall``: candidate rules run as the product runs them (``--extra '{"act": true, "window":
200, "fall": 150, "rate_decay": 0.1}'``, each its own ``--variant``): the sketch settles
sooner and the step size then falls before the run ends. Chosen leave-one-out among the
variants named: for each clip, the one with the fewest of the other clips over the tolerance
(against their constant-rate 900 steps: chamfer, similarity and jitter), then the least cost
in full-size steps (a small step's measured seconds against a full one's, in the same run);
scored on the held-out clip.

    python benchmarks/convergence.py fall --variants fall200,fall150 [--clips ...]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

# The benchmarks' one way to name the data (benchmarks/ is on the path).
from claims import DATA

RESULTS = Path("benchmarks/results/convergence")
DAVIS15 = tuple(sorted(p.name for p in (DATA / "davis").iterdir() if p.is_dir()))
CLIPS = DAVIS15
TRACE_EVERY = 10
TRACE_TIMES = 32
SCORED = (0, 50, 100, 150, 200, 250, 300, 350, 400, 450, 500, 600, 700, 800, 900)
KEYS = (
    "edge_chamfer",
    "encoder_similarity",
    "jitter",
    "spread",
    "outline_coverage",
    "ink_outside",
    "dots",
)


def clip_source(name: str) -> tuple[Path, Path, float]:
    folder = DATA / "davis" / name
    return folder / "frames", folder / "masks", 24.0


def decaying_rate(start: float, decay: float) -> None:
    """Patch the loop's steps to a learning rate held for the first half of the steps and
    then falling linearly to ``decay`` x its setting at the last (a variant measured here)."""
    from dmt_core.pipeline.optimise.loop import Optimisation

    step = Optimisation.step

    def scheduled(self):
        share = self.iteration / max(1, self.config.iterations)
        factor = 1.0 if share < start else 1 - (1 - decay) * (share - start) / (1 - start)
        self.optimiser.lr = self.config.learning_rate * factor
        return step(self)

    Optimisation.step = scheduled


def run_one(name: str, iterations: int, extra: dict, variant: str = "") -> None:
    """The child: one clip's run, its trace and its scores (``results/convergence/NAME``, or
    ``results/convergence/VARIANT/NAME``)."""
    from dmt_core import Video, get_plugin
    from dmt_core.evaluation import evaluate
    from dmt_core.pipeline import OutputSettings, Plugins, RunConfig, run
    from dmt_core.pipeline.optimise import schedule as loop_schedule
    from dmt_core.pipeline.optimise import settling
    from dmt_core.pipeline.optimise.settling import Settling
    from dmt_core.progress import ProgressUpdate

    # A candidate rule acts ("act": the run stops, after its fall, where the product would),
    # with its window and fall patched in; otherwise the check losses are computed all along
    # (a threshold above 0) but never acted on: the curve a threshold is chosen from.
    acting = extra.pop("act", False)
    settling.SETTLE_WINDOW = extra.pop("window", settling.SETTLE_WINDOW)
    settling.FALL_STEPS = extra.pop("fall", settling.FALL_STEPS)
    loop_schedule.COARSE_SHARE = extra.pop("coarse_share", loop_schedule.COARSE_SHARE)
    if not acting:
        Settling.settled = lambda self, fell: False  # type: ignore[method-assign]

    schedule = extra.pop("decay", None)
    if schedule is not None:
        decaying_rate(*schedule)
    frames, masks, fps = clip_source(name)
    out = RESULTS / variant / name
    out.mkdir(parents=True, exist_ok=True)
    video = Video.open(frames, fps=fps)
    plugins = Plugins(
        tracker=get_plugin("tracker", "lk"),
        masker=get_plugin("masker", "files", folder=str(masks)),
        encoder=get_plugin("encoder", "kornia"),
        rasterizer=get_plugin("rasterizer", "soft"),
        exporters=(get_plugin("exporter", "dmt"),),
        losses={n: get_plugin("loss", n) for n in ("semantic", "geometric", "consistency")},
    )
    # Traced runs check at a threshold they never reach; acting ones at the run's own.
    config = RunConfig(iterations=iterations, **{**({} if acting else {"settle": 0.01}), **extra})
    times = np.linspace(0, 1, TRACE_TIMES)
    trace, snapshots = {}, {}

    def watch(update: ProgressUpdate) -> None:
        step = int(update.completed)
        if update.stage != "optimising" or update.snapshot is None or step in trace:
            return
        if step % TRACE_EVERY == 0 or step in SCORED:
            animation = update.snapshot()
            trace[step] = animation.control_points(times)
            if step in SCORED and not acting:
                snapshots[step] = animation

    result = run(video, out / "run", plugins, config, OutputSettings(force=True), progress=watch)
    if acting:  # scored where it stopped
        snapshots[len(result.record["losses"])] = result.animation
    steps = sorted(trace)
    np.savez_compressed(
        out / "trace.npz", steps=np.array(steps), points=np.stack([trace[s] for s in steps])
    )
    record = result.record
    scores = {}
    for step, animation in sorted(snapshots.items()):
        values = evaluate(
            animation,
            video,
            plugins.rasterizer,
            plugins.encoder,
            plugins.masker,
            None,
            record,
        ).as_dict()
        scores[step] = {key: values[key] for key in KEYS}
    (out / "scores.json").write_text(
        json.dumps(
            {
                "clip": name,
                "config": record["config"],
                "frames": len(record["frames"]["video_indices"]),
                "timings": record["timings"],
                "events": record["events"],
                "losses": [row["total"] for row in record["losses"]],
                "checks": record["checks"],
                "scores": scores,
            },
            indent=1,
        )
    )


def run_all(clips: list[str], jobs: int, iterations: int, extra: dict, variant: str) -> None:
    def child(name: str) -> None:
        command = [sys.executable, __file__, "one", name, "--iterations", str(iterations)]
        command += ["--extra", json.dumps(extra), "--variant", variant]
        done = subprocess.run(command, capture_output=True, text=True)
        print(name, "ok" if done.returncode == 0 else done.stderr[-1500:], flush=True)

    with ThreadPoolExecutor(jobs) as pool:
        list(pool.map(child, clips))


#: A stop may cost at most this against the end of the full run (the mean of its last three
#: scored steps, which evens out one snapshot's noise): chamfer 5% (about the difference
#: between two seeds of one build), encoder similarity 0.002.
CHAMFER_TOLERANCE, SIMILARITY_TOLERANCE = 0.05, 0.002
#: The acting candidates (``fall``) change the step size, which may shake the strokes from
#: frame to frame where the settle rule alone could not: their jitter may grow by 10% at most.
JITTER_TOLERANCE = 0.10
SHAPE_KEYS = ("spread", "outline_coverage", "ink_outside", "dots")
WINDOWS = (100, 150, 200, 250, 300, 400, 500)
RULES = ("best", "halves", "slope")
#: The checks the rule reads: every other one traced (each costs about 3 steps' time).
CHECK_EVERY = 50
THRESHOLDS = (0.002, 0.005, 0.01, 0.02, 0.03, 0.05, 0.08, 0.1, 0.15, 0.2)


def load(clips: list[str]) -> dict[str, dict]:
    found = {}
    for name in clips:
        path = RESULTS / name / "scores.json"
        if path.is_file():
            found[name] = json.loads(path.read_text())
    return found


def motion(name: str, lag_steps: int = 100) -> dict[int, float]:
    """The strokes' mean control-point displacement over the ``lag_steps`` before each traced
    step of a clip's run, canvas px (the first criterion tried: it floors, docs/pipeline.md)."""
    with np.load(RESULTS / name / "trace.npz") as data:
        steps, points = data["steps"], data["points"]
    lag = lag_steps // TRACE_EVERY
    moved = np.linalg.norm(points[lag:] - points[:-lag], axis=-1).mean(axis=(1, 2, 3))
    return {
        int(step): round(float(value), 2) for step, value in zip(steps[lag:], moved, strict=True)
    }


def fell_by(kept: list[tuple[int, float]], step: int, window: int, rule: str) -> float | None:
    """How much the check loss fell by ``step`` under ``rule``: ``best`` (the best of the last
    ``window`` steps against the best before them), ``halves`` (the mean of the last half
    window against the mean of the half before it) or ``slope`` (the fall over the window of
    the least-squares line through its losses); None until the kept losses cover it."""
    if rule == "best":
        before = [v for s, v in kept if s <= step - window]
        if not before:
            return None
        return (min(before) - min(v for s, v in kept if s > step - window)) / min(before)
    if not kept or kept[0][0] > step - window + CHECK_EVERY:
        return None
    if rule == "slope":  # the least-squares line through the window's losses
        xs = np.array([s for s, _ in kept if s > step - window], float)
        ys = np.array([v for s, v in kept if s > step - window])
        slope = np.polyfit(xs, ys, 1)[0]
        return float(-slope * window / ys.mean())
    half = window // 2
    recent = [v for s, v in kept if s > step - half]
    before = [v for s, v in kept if step - window < s <= step - half]
    return (np.mean(before) - np.mean(recent)) / np.mean(before)


def stop_step(run: dict, window: int, threshold: float, rule: str) -> int:
    """Where the settle rule stops this traced run: the first check at which the loss fell
    by less than ``threshold`` (:func:`fell_by`), the kept losses starting again at each
    respawn the run made; the last step if none."""
    restarts = sorted(e["iteration"] for e in run["events"] if e["event"].startswith("dots"))
    kept: list[tuple[int, float]] = []
    for step, loss in run["checks"]:
        if step % CHECK_EVERY:
            continue
        if restarts and step >= restarts[0]:  # the respawn comes before that step's check
            restarts.pop(0)
            kept = []
        kept.append((step, loss))
        fell = fell_by(kept, step, window, rule)
        if fell is not None and fell < threshold:
            return step
    return len(run["losses"])


def fidelity_at(run: dict, step: int) -> tuple[float, float]:
    """(chamfer, similarity) at ``step``, linear between the scored steps."""
    steps = np.array([int(s) for s in run["scores"]])
    chamfer = np.array([v["edge_chamfer"] for v in run["scores"].values()])
    similarity = np.array([v["encoder_similarity"] for v in run["scores"].values()])
    return float(np.interp(step, steps, chamfer)), float(np.interp(step, steps, similarity))


def cost_of_stopping(run: dict, step: int) -> dict:
    ends = [s for s in run["scores"] if int(s) >= 700]
    chamfer_end = float(np.mean([run["scores"][s]["edge_chamfer"] for s in ends]))
    similarity_end = float(np.mean([run["scores"][s]["encoder_similarity"] for s in ends]))
    chamfer, similarity = fidelity_at(run, step)
    extra = chamfer / chamfer_end - 1
    lost = similarity_end - similarity
    return {
        "step": step,
        "chamfer_over_end": round(extra, 4),
        "similarity_under_end": round(lost, 4),
        "within": bool(extra <= CHAMFER_TOLERANCE and lost <= SIMILARITY_TOLERANCE),
    }


def best_rule(runs: dict[str, dict]) -> tuple[str, int, float]:
    """The (rule, window, threshold) with the fewest mean steps among those whose stop is
    within the tolerance on the most runs of ``runs``."""
    scored = []
    for rule in RULES:
        for window in WINDOWS:
            for threshold in THRESHOLDS:
                costs = [
                    cost_of_stopping(r, stop_step(r, window, threshold, rule))
                    for r in runs.values()
                ]
                misses = sum(not c["within"] for c in costs)
                steps = np.mean([c["step"] for c in costs])
                scored.append((misses, steps, rule, window, threshold))
    _, _, rule, window, threshold = min(scored)
    return rule, window, threshold


def choose(clips: list[str]) -> dict:
    """Leave-one-out: each clip's stop under the rule chosen on the others; and the rule
    chosen on all (the default)."""
    runs = load(clips)
    held_out = {}
    for name, run in runs.items():
        rule, window, threshold = best_rule({k: v for k, v in runs.items() if k != name})
        held_out[name] = {
            "rule": rule,
            "window": window,
            "threshold": threshold,
            "frames": run["frames"],
            **cost_of_stopping(run, stop_step(run, window, threshold, rule)),
        }
    rule, window, threshold = best_rule(runs)
    result = {
        "tolerance": {"chamfer": CHAMFER_TOLERANCE, "similarity": SIMILARITY_TOLERANCE},
        "chosen_on_all": {"rule": rule, "window": window, "threshold": threshold},
        "held_out": held_out,
        "mean_step_held_out": float(np.mean([h["step"] for h in held_out.values()])),
        "within_held_out": sum(h["within"] for h in held_out.values()),
    }
    (RESULTS / "choice.json").write_text(json.dumps(result, indent=1))
    curves(runs, held_out)
    return result


def curves(runs: dict[str, dict], held_out: dict[str, dict]) -> None:
    """One panel per clip: the check loss (grey), chamfer (blue) and encoder similarity
    (green, upside down: lower is better for all three) over the steps, each scaled to its
    own range; red: the held-out stop."""
    from PIL import Image, ImageDraw

    width, height, columns = 300, 150, 5
    rows = -(-len(runs) // columns)
    sheet = Image.new("RGB", (width * columns, height * rows), "white")
    draw = ImageDraw.Draw(sheet)
    for index, (name, run) in enumerate(sorted(runs.items())):
        box = ((index % columns) * width, (index // columns) * height, width, height)
        steps = len(run["losses"])
        checks = np.array(run["checks"])
        scored = [int(s) for s in run["scores"]]
        chamfer = [v["edge_chamfer"] for v in run["scores"].values()]
        similarity = [-v["encoder_similarity"] for v in run["scores"].values()]
        for xs, ys, colour in (
            (checks[:, 0], checks[:, 1], (150, 150, 150)),
            (scored, chamfer, (40, 80, 220)),
            (scored, similarity, (30, 160, 60)),
        ):
            draw.line(panel_points(box, steps, xs, ys), fill=colour, width=2)
        stop = held_out[name]["step"]
        left, top = box[:2]
        x = left + 10 + (width - 20) * stop / steps
        draw.line([(x, top + 20), (x, top + height - 10)], fill=(220, 30, 30), width=2)
        draw.text((left + 10, top + 4), f"{name} ({run['frames']} f): stop {stop}", fill="black")
    sheet.save(RESULTS / "curves.png")


def panel_points(box: tuple[int, int, int, int], steps: int, xs, ys) -> list[tuple[float, float]]:
    """A curve's points in its panel ``box`` (left, top, width, height), y scaled to its range."""
    left, top, width, height = box
    values = np.asarray(ys, float)
    scaled = (values - values.min()) / ((values.max() - values.min()) or 1.0)
    return [
        (left + 10 + (width - 20) * x / steps, top + 20 + (height - 30) * (1 - y))
        for x, y in zip(xs, scaled, strict=True)
    ]


def fall_costs(variant: str, clips: list[str]) -> dict[str, dict]:
    """Each clip's stop under an acting ``variant`` and what it cost against the end of the
    clip's constant-rate run (:func:`cost_of_stopping`'s measures)."""
    costs = {}
    for name in clips:
        reference = json.loads((RESULTS / name / "scores.json").read_text())
        ran = json.loads((RESULTS / variant / name / "scores.json").read_text())
        ((step, score),) = ran["scores"].items()
        ends = [s for s in reference["scores"] if int(s) >= 700]
        end = {k: float(np.mean([reference["scores"][s][k] for s in ends])) for k in KEYS}
        extra = score["edge_chamfer"] / end["edge_chamfer"] - 1
        lost = end["encoder_similarity"] - score["encoder_similarity"]
        shaken = score["jitter"] / end["jitter"] - 1
        costs[name] = {
            "step": int(step),
            **step_seconds(RESULTS / variant / name / "run" / "run.json"),
            "chamfer_over_end": round(float(extra), 4),
            "similarity_under_end": round(float(lost), 4),
            "jitter_over_end": round(float(shaken), 4),
            "within": bool(
                extra <= CHAMFER_TOLERANCE
                and lost <= SIMILARITY_TOLERANCE
                and shaken <= JITTER_TOLERANCE
            ),
            "shape_end": {k: round(end[k], 4) for k in SHAPE_KEYS},
            "shape": {k: round(float(score[k]), 4) for k in SHAPE_KEYS},
        }
    return costs


def step_seconds(record_path: Path) -> dict:
    """The steps a run encoded small (before its "encoder at full size" event) and the mean
    seconds of those and of the full-size ones, settle checks left out: the two step costs
    measured in the same process, beside the same neighbours."""
    record = json.loads(record_path.read_text())
    seconds = np.array([r["seconds"] - r.get("check_s", 0.0) for r in record["losses"]])
    refined = [e["iteration"] for e in record["events"] if e["event"] == "encoder at full size"]
    small = refined[0] if refined else 0
    coarse_s = float(seconds[:small].mean()) if small else 0.0
    full_s = float(seconds[small:].mean())
    return {
        "coarse_steps": small,
        "coarse_step_s": round(coarse_s, 4),
        "full_step_s": round(full_s, 4),
        # The run's cost in full-size steps: what a held-out choice ranks variants by.
        "full_steps_worth": round(len(seconds) - small + small * coarse_s / full_s, 1),
    }


def choose_fall(variants: list[str], clips: list[str]) -> dict:
    """Leave-one-out among acting variants (:func:`fall_costs`)."""
    costs = {variant: fall_costs(variant, clips) for variant in variants}
    held_out = {}
    for name in clips:
        ranked = []
        for variant, cost in costs.items():
            others = [c for clip, c in cost.items() if clip != name]
            misses = sum(not c["within"] for c in others)
            ranked.append((misses, np.mean([c["full_steps_worth"] for c in others]), variant))
        variant = min(ranked)[2]
        held_out[name] = {"variant": variant, **costs[variant][name]}
    result = {
        "variants": {
            v: {
                "mean_step": float(np.mean([c["step"] for c in cost.values()])),
                "mean_full_steps_worth": float(
                    np.mean([c["full_steps_worth"] for c in cost.values()])
                ),
                "within": sum(c["within"] for c in cost.values()),
                "clips": cost,
            }
            for v, cost in costs.items()
        },
        "held_out": held_out,
        "mean_step_held_out": float(np.mean([h["step"] for h in held_out.values()])),
        "mean_full_steps_worth_held_out": float(
            np.mean([h["full_steps_worth"] for h in held_out.values()])
        ),
        "within_held_out": sum(h["within"] for h in held_out.values()),
    }
    (RESULTS / "fall_choice.json").write_text(json.dumps(result, indent=1))
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("run", "one", "choose", "motion", "fall"))
    parser.add_argument("name", nargs="?")
    parser.add_argument("--clips", default=",".join(CLIPS))
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--iterations", type=int, default=900)
    parser.add_argument("--extra", default="{}", help="RunConfig fields as JSON")
    parser.add_argument("--variant", default="", help="a folder of results/convergence")
    parser.add_argument("--variants", default="", help="fall: the acting variants, a,b,...")
    args = parser.parse_args()
    if args.action == "one":
        run_one(args.name, args.iterations, json.loads(args.extra), args.variant)
    elif args.action == "run":
        extra = json.loads(args.extra)
        run_all(args.clips.split(","), args.jobs, args.iterations, extra, args.variant)
    elif args.action == "fall":
        found = choose_fall(args.variants.split(","), args.clips.split(","))
        print(json.dumps({k: v for k, v in found.items() if k != "variants"}, indent=1))
    elif args.action == "motion":
        for name in args.clips.split(","):
            moved = motion(name)
            print(name, {step: moved[step] for step in (300, 600, 900) if step in moved})
    else:
        print(json.dumps(choose(args.clips.split(",")), indent=1))


if __name__ == "__main__":
    main()
