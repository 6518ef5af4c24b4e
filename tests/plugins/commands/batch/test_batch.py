"""`dmt batch`: manifests, an embedded Ray run end to end, a bad clip, skipping finished clips,
a worker killed mid-clip (SIGKILL) resuming from its checkpoint, and several Ray nodes."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from dmt_cli.main import cli
from dmt_core.errors import DmtError, InputError
from dmt_core.testing import samples
from dmt_plugins.commands.batch.cluster import EMBEDDED_SYSTEM_CONFIG
from dmt_plugins.commands.batch.command import run_options
from dmt_plugins.commands.batch.manifest import read_jobs
from tests.support import HANG_GUARD_S, WEB

FAST = ["--iterations", "4", "--strokes", "5", "--size", "64", "--fps", "8"]
#: Long enough to be interrupted after a checkpoint (about 0.1 s an iteration here since issue
#: 19's encoder speed-up: 24 iterations let a clip finish before its node could be lost).
SLOW = [
    "--iterations",
    "80",
    "--checkpoint-every",
    "3",
    "--strokes",
    "5",
    "--size",
    "64",
    "--fps",
    "8",
    "--exporter",
    "dmt",
]


@pytest.fixture(scope="module")
def clips(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder of two generated clips (frame folders) and one broken video."""
    root = tmp_path_factory.mktemp("batch")
    for name, size in (("fish", 96), ("small", 80)):
        frames, _ = samples.write_demo_clip(root / "made" / name, frames=8, size=size)
        frames.rename(root / "made" / f"{name}-frames")
    inputs = root / "in"
    inputs.mkdir()
    for name in ("fish", "small"):
        (root / "made" / f"{name}-frames").rename(inputs / name)
    (inputs / "broken.mp4").write_text("not a video")
    return inputs


def invoke(*args: object):
    return CliRunner().invoke(cli, [str(a) for a in args])


def assert_like_dmt_run(video: Path, folder: Path, options, tmp_path: Path) -> None:
    """``folder``'s animation.dmt is byte-identical to what ``dmt run video`` makes."""
    alone = tmp_path / "alone"
    assert invoke("run", video, "-o", alone, "-q", *options).exit_code == 0
    assert (folder / "animation.dmt").read_bytes() == (alone / "animation.dmt").read_bytes()


def test_manifests_and_folders(clips: Path, tmp_path: Path) -> None:
    assert [j.name for j in read_jobs(clips)] == ["broken", "fish", "small"]
    manifest = tmp_path / "clips.toml"
    manifest.write_text(
        f'[defaults]\nstrokes = 8\n\n[[clip]]\nvideo = "{clips / "fish"}"\nname = "a"\n'
        f'weight = ["consistency=0"]\ncache-targets = false\n\n'
        f'[[clip]]\nvideo = "{clips / "small"}"\nstrokes = 12\n'
    )
    a, b = read_jobs(manifest, run_options(["--size", "64", "--exporter", "svg"]))
    assert a.given == {
        "exporter": {"names": ["svg"]},
        "run": {
            "size": "64",
            "strokes": 8,
            "weights": {"consistency": 0.0},
            "cache_targets": False,
        },
    }
    assert b.name == "small" and b.given["run"] == {"size": "64", "strokes": 12}
    assert a.selection().config.weights["consistency"] == 0
    table = tmp_path / "clips.csv"
    table.write_text(f"video,name,strokes,mask\n{clips / 'fish'},x,4,\n")
    (job,) = read_jobs(table)
    assert job.name == "x" and job.given == {"run": {"strokes": "4"}} and "mask" not in job.inputs


def test_options_after_the_separator_add_to_a_clip_s_repeatable_ones(clips: Path, tmp_path) -> None:
    manifest = tmp_path / "clips.toml"
    manifest.write_text(
        f'[[clip]]\nvideo = "{clips / "fish"}"\nexporter = "lottie"\nweight = ["semantic=2"]\n'
        'strokes = 9\noption = "exporter.precision=1"\n'
    )
    leading = run_options(["--exporter", "svg", "--weight", "consistency=0", "--strokes", "3"])
    (job,) = read_jobs(manifest, leading)
    selection = job.selection()
    exporters = selection.plugins.choices["exporter"]
    assert exporters.names == ("svg", "lottie")
    config = selection.config
    assert config.strokes == 9 and config.weights["semantic"] == 2
    assert config.weights["consistency"] == 0
    assert [options.precision for _, options in exporters.built] == [1, 1]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[[clip]]\nstrokes = 3\n", "has no `video`"),
        ('[[clip]]\nvideo = "nowhere.mp4"\n', "does not exist"),
        ('[[clip]]\nvideo = "."\nforce = true\n', "dmt batch sets these itself"),
        ('[[clip]]\nvideo = "."\n[[clip]]\nvideo = "."\n', "more than once"),
        ("[clips]\nvideo = 1\n", "it takes [defaults] and [[clip]]"),
        ("video = [", "not valid TOML"),
        ('[[clip]]\nvideo = "."\nstrokez = 3\n', "clip 1: unknown dmt run option 'strokez'"),
        ('[[clip]]\nvideo = "."\nstrokes = 0\n', "clip 1: .*strokes"),
        ('[[clip]]\nvideo = "."\ntracker = "lkk"\n', "clip 1: .*lkk"),
        ('[[clip]]\nvideo = "."\noption = "tracker.pointz=3"\n', "clip 1: .*pointz"),
        ('[[clip]]\nvideo = "."\nweight = "consistency"\n', "clip 1: option 'weight'"),
    ],
)
def test_manifest_errors_are_one_line(tmp_path: Path, text: str, message: str) -> None:
    manifest = tmp_path / "m.toml"
    manifest.write_text(text)
    with pytest.raises(DmtError, match=message.replace("[", r"\[").replace("]", r"\]")):
        read_jobs(manifest)


@pytest.mark.parametrize(
    ("after", "message"),
    [
        (["--force"], "the options after -- sets force: dmt batch sets these itself"),
        (["--mask", "nowhere.png"], "the options after --: mask .* does not exist"),
        (["--strokez", "3"], "after --: No such option '--strokez'"),
    ],
)
def test_bad_options_after_the_separator_are_one_line(clips, tmp_path, after, message) -> None:
    result = invoke("batch", clips, "-o", tmp_path / "out", "-q", "--", *after)
    assert result.exit_code == (2 if "No such" in message else 1), result.output
    assert re.search(message, result.output) and not (tmp_path / "out").exists()


def test_without_ray_the_command_says_what_to_install(clips, tmp_path, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)
    result = invoke("batch", clips, "-o", tmp_path / "out")
    assert result.exit_code == 1
    assert result.output.strip() == "Error: dmt batch needs Ray: pip install 'dmt-sketch[batch]'"
    assert not (tmp_path / "out").exists()


def test_batch_runs_every_clip_records_failures_and_skips_finished(clips, tmp_path) -> None:
    out = tmp_path / "out"
    result = invoke("batch", clips, "-o", out, "--", *FAST)  # with the live display
    assert result.exit_code == 1, result.output  # the broken clip failed
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    record = json.loads((out / "batch.json").read_text())
    status = {c["name"]: c["status"] for c in record["clips"]}
    assert status == {"broken": "failed", "fish": "done", "small": "done"}
    broken = next(c for c in record["clips"] if c["name"] == "broken")
    assert str(clips / "broken.mp4") in broken["error"] and "\n" not in broken["error"]
    assert sorted(p.name for p in out.iterdir()) == ["batch.json", "fish", "index.html", "small"]
    # Exactly what `dmt run` writes for the clip, byte for byte.
    alone = tmp_path / "alone"
    assert invoke("run", clips / "fish", "-o", alone, "-q", *FAST).exit_code == 0
    for name in ("animation.dmt", "sketch.svg", "tracks.npz"):
        assert (out / "fish" / name).read_bytes() == (alone / name).read_bytes(), name
    check_gallery(out / "index.html", tmp_path)
    again = invoke("batch", clips, "-o", out, "-q", "--", *FAST)
    status = {c["name"]: c["status"] for c in json.loads((out / "batch.json").read_text())["clips"]}
    assert again.exit_code == 1 and status == {
        "broken": "failed",
        "fish": "skipped",
        "small": "skipped",
    }


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
BROWSER = CHROMIUM and shutil.which("node") and (WEB / "node_modules/playwright-core").exists()


def check_gallery(page: Path, tmp_path: Path) -> None:
    """One card per clip, images inline, the failed clip with its error; in Chromium (where
    there is one) the page loads nothing but itself and every image decodes."""
    text = page.read_text()
    assert re.findall(r'data-clip="([^"]+)"', text) == ["broken", "fish", "small"]
    assert "failed: cannot read video" in text and "default-src 'none'" in text
    assert not re.search(r'src="(?!data:)', text)
    assert 'href="fish/report.html"' in text and (page.parent / "fish" / "report.html").is_file()
    if not BROWSER:
        return
    spec = tmp_path / "gallery.json"
    spec.write_text(
        json.dumps({"chromium": CHROMIUM, "url": page.as_uri(), "width": 1200, "height": 900})
    )
    done = subprocess.run(
        ["node", str(WEB / "gallery.js"), str(spec)],
        capture_output=True,
        text=True,
        timeout=180,
        cwd=WEB,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    state = json.loads(done.stdout.strip().splitlines()[-1])
    assert state["requests"] == [page.as_uri()[:80]] and state["errors"] == []  # (cut to 80)
    shown = {c["name"]: c for c in state["clips"]}
    assert shown["broken"]["failed"] and shown["broken"]["images"] == []
    assert all(width > 0 for width in shown["fish"]["images"] + shown["small"]["images"])
    assert len(shown["fish"]["images"]) == 2


def test_the_live_line_names_each_running_clip_s_stage() -> None:
    from dmt_plugins.commands.batch.command import line

    counts = {"done": 2, "failed": 1, "running": 2}
    stages = {"fish": "optimising 120/300", "dog": "tracking 40/80"}
    assert line(counts, stages) == (
        "clips: 2 done, 1 failed, 2 running (dog tracking 40/80, fish optimising 120/300)"
    )
    assert line(counts, {}) == "clips: 2 done, 1 failed, 2 running"


#: The tests' local clusters run their workers as the embedded Ray does, at the tests' own
#: priority (Ray's nice 15 starves them beside busy jobs: a test's clip crawled at 4%).
AT_OUR_PRIORITY = {"_system_config": EMBEDDED_SYSTEM_CONFIG}


def test_a_killed_worker_resumes_from_its_checkpoint(clips, tmp_path, monkeypatch) -> None:
    """SIGKILL the real worker process once the clip has checkpointed: Ray retries the task on a
    new worker, which resumes; the result is byte-identical to an uninterrupted run."""
    from dmt_plugins.commands.batch.driver import BatchSettings, run_batch

    scratch = tmp_path / "scratch"
    monkeypatch.setenv("DMT_BATCH_SCRATCH", str(scratch))
    jobs = [j for j in read_jobs(clips, run_options(SLOW)) if j.name == "fish"]
    killed = []

    def kill_once_checkpointed() -> None:
        # The worker runs only in short steps between two SIGSTOPs, and the checkpoint is
        # looked for while it is stopped: it cannot finish unseen however busy the machine.
        deadline = time.time() + HANG_GUARD_S
        while time.time() < deadline and not killed:
            for folder in scratch.glob("*"):
                if (folder / "pid").is_file():
                    step_until_checkpointed(int((folder / "pid").read_text()), folder, deadline)
                    killed.append(folder.name)
                    return
            time.sleep(0.05)

    def step_until_checkpointed(pid: int, folder: Path, deadline: float) -> None:
        os.kill(pid, signal.SIGSTOP)
        while not (folder / "out" / "checkpoint.npz").is_file() and time.time() < deadline:
            os.kill(pid, signal.SIGCONT)
            time.sleep(0.02)
            os.kill(pid, signal.SIGSTOP)
        os.kill(pid, signal.SIGKILL)

    killer = threading.Thread(target=kill_once_checkpointed)
    killer.start()
    shown: list[dict[str, str]] = []
    (record,) = run_batch(
        jobs, tmp_path / "out", BatchSettings(retries=2), lambda _, running: shown.append(running)
    )
    killer.join()
    # The live display saw the clip's iterations while it ran.
    assert any(re.fullmatch(r"optimising \d+/80", s.get("fish", "")) for s in shown), shown[-5:]
    assert killed, "the clip finished before its worker could be killed"
    assert record.status == "done", record.error
    assert record.attempts == 2 and record.resumed
    assert_like_dmt_run(clips / "fish", tmp_path / "out" / "fish", SLOW, tmp_path)


def test_a_terminated_driver_says_what_finished_and_the_same_command_resumes(clips, tmp_path):
    """SIGTERM to a real `dmt batch` process once one clip is finished and another runs: one
    line saying what finished, exit 130, only finished clips in OUTROOT; the same command again
    skips them and does the rest."""
    manifest = tmp_path / "clips.toml"
    manifest.write_text(
        f'[[clip]]\nvideo = "{clips / "fish"}"\n\n'
        f'[[clip]]\nvideo = "{clips / "small"}"\niterations = 80\n'
    )
    out = tmp_path / "out"
    command = [
        sys.executable,
        "-m",
        "dmt_cli",
        "batch",
        str(manifest),
        "-o",
        str(out),
        "-q",
        "--no-report",
        "--",
        *FAST,
    ]
    driver = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + HANG_GUARD_S
    while not (out / "fish").is_dir() and time.time() < deadline and driver.poll() is None:
        time.sleep(0.1)
    driver.terminate()
    _, stderr = driver.communicate(timeout=HANG_GUARD_S)
    assert driver.returncode == 130, stderr
    assert stderr.strip() == (
        f"Error: interrupted with 1 of 2 clips finished in {str(out)!r}: run the same command "
        "again to do the rest (running clips resume from checkpoints)"
    )
    assert sorted(p.name for p in out.iterdir()) == ["fish"]
    again = invoke(*command[3:])
    assert again.exit_code == 0, again.output
    status = {c["name"]: c["status"] for c in json.loads((out / "batch.json").read_text())["clips"]}
    assert status == {"fish": "skipped", "small": "done"}


def test_clips_spread_over_several_nodes(clips, tmp_path) -> None:
    """Two Ray nodes of one CPU on this machine (ray.cluster_utils.Cluster), joined by address:
    the two clips run one on each, with the results of a single machine."""
    from ray.cluster_utils import Cluster

    from dmt_plugins.commands.batch.driver import BatchSettings, run_batch

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, **AT_OUR_PRIORITY})
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        jobs = [j for j in read_jobs(clips, run_options(FAST)) if j.name != "broken"]
        settings = BatchSettings(address=cluster.address, ship_inputs=False, report=False)
        records = run_batch(jobs, tmp_path / "out", settings, None)
    finally:
        cluster.shutdown()
    assert [r.status for r in records] == ["done", "done"]
    assert len({r.node for r in records}) == 2, [r.node for r in records]
    assert_like_dmt_run(clips / "small", tmp_path / "out" / "small", FAST, tmp_path)


def test_a_cluster_joined_through_ray_client(clips, tmp_path) -> None:
    """--address ray://HOST:PORT (Ray's client, whose driver runs on the head): the clip's
    files travel as bytes and come back as a single machine's."""
    import socket

    from ray.cluster_utils import Cluster

    from dmt_plugins.commands.batch.driver import BatchSettings, run_batch

    with socket.socket() as probe:  # a free port for the client server
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    cluster = Cluster(
        initialize_head=True,
        head_node_args={"num_cpus": 1, "ray_client_server_port": port, **AT_OUR_PRIORITY},
    )
    try:
        deadline = time.time() + 60  # the head starts its client server after it is up
        while time.time() < deadline:
            with socket.socket() as knock:
                if knock.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.2)
        jobs = [j for j in read_jobs(clips, run_options(FAST)) if j.name == "small"]
        settings = BatchSettings(address=f"ray://127.0.0.1:{port}", report=False)
        (record,) = run_batch(jobs, tmp_path / "out", settings, None)
    finally:
        cluster.shutdown()
    assert record.status == "done", record.error
    assert_like_dmt_run(clips / "small", tmp_path / "out" / "small", FAST, tmp_path)


class FlakyRay:
    """Stands in for the ``ray`` module: ``init`` fails as a lost client server does, ``fails``
    times, then connects."""

    def __init__(self, fails: int, error: Exception) -> None:
        self.fails, self.error, self.calls, self.shutdowns = fails, error, 0, 0

    def init(self, **_: object) -> None:
        self.calls += 1
        if self.calls <= self.fails:
            raise self.error

    def shutdown(self) -> None:
        self.shutdowns += 1


@pytest.mark.parametrize(
    ("address", "fails", "error", "calls", "joined"),
    [
        ("ray://127.0.0.1:{port}", 2, ConnectionAbortedError("Initialization failure"), 3, True),
        ("ray://127.0.0.1:{port}", 3, RuntimeError("Starting Ray client server failed"), 3, False),
        ("ray://127.0.0.1:{port}", 1, ConnectionError("ray client connection timeout"), 2, True),
        ("ray://127.0.0.1:{port}", 1, ValueError("bad address"), 1, False),  # not a lost server
        ("127.0.0.1:{port}", 1, ConnectionError("no GCS"), 1, False),  # not Ray's client: once
    ],
)
def test_joining_through_ray_client_survives_a_lost_client_server(
    address, fails, error, calls, joined
) -> None:
    """Ray's client server sometimes loses the process it starts for a client (ray#63202) or
    starts it too slowly: the connection is tried again, up to CLIENT_ATTEMPTS times; other
    failures are not retried. Every failed connection is shut down, so that it leaves nothing
    for the next ``ray.init`` in the process to trip on."""
    import socket

    from dmt_plugins.commands.batch.cluster import _connect

    fake = FlakyRay(fails, error)
    with socket.socket() as listener:  # an address that accepts connections
        listener.bind(("127.0.0.1", 0))
        listener.listen()
        where = address.format(port=listener.getsockname()[1])
        if joined:
            _connect(fake, where)
        else:
            with pytest.raises(InputError, match="cannot join the Ray cluster"):
                _connect(fake, where)
    assert fake.calls == calls
    assert fake.shutdowns == min(fails, calls)


def test_a_lost_node_s_clip_resumes_on_another_node(clips, tmp_path, monkeypatch) -> None:
    """A head with no CPUs (the driver's node, where the board lives) and two nodes of one CPU,
    each with its own scratch folder (no shared disk): the node running the clip is killed once
    the board holds the clip's checkpoint; Ray retries it on the other node, which resumes from
    the board's copy; the result is byte-identical to an uninterrupted run."""
    import ray
    from ray.cluster_utils import Cluster

    from dmt_plugins.commands.batch import driver
    from dmt_plugins.commands.batch.driver import BatchSettings, run_batch

    boards: list = []  # the batch's board, seen from this (the driver's) process
    start_board = driver._start_board
    monkeypatch.setattr(
        driver, "_start_board", lambda r: boards.append(start_board(r)) or boards[0]
    )

    quick_death = {"health_check_period_ms": 500, "health_check_failure_threshold": 3}
    cluster = Cluster(
        initialize_head=True,
        head_node_args={"num_cpus": 0, "_system_config": {**quick_death, **EMBEDDED_SYSTEM_CONFIG}},
    )
    scratches = {}
    for name in ("a", "b"):
        scratch = tmp_path / f"scratch-{name}"
        node = cluster.add_node(num_cpus=1, env_vars={"DMT_BATCH_SCRATCH": str(scratch)})
        scratches[scratch] = node
    cluster.wait_for_nodes()
    jobs = [j for j in read_jobs(clips, run_options(SLOW)) if j.name == "fish"]
    lost: list[str] = []

    def board_holds_the_checkpoint() -> bool:
        return bool(boards) and jobs[0].digest() in ray.get(boards[0].kept.remote())

    def lose_the_node_once_checkpointed() -> None:
        deadline = time.time() + HANG_GUARD_S
        while time.time() < deadline:
            for scratch, node in scratches.items():
                # Lost only once the board has the checkpoint: no race with its shipping.
                if any(scratch.glob("*/out/checkpoint.npz")) and board_holds_the_checkpoint():
                    lost.append(node.node_id)
                    cluster.remove_node(node, allow_graceful=False)
                    return
            time.sleep(0.05)

    killer = threading.Thread(target=lose_the_node_once_checkpointed)
    killer.start()
    try:
        settings = BatchSettings(address=cluster.address, ship_inputs=False, report=False)
        (record,) = run_batch(jobs, tmp_path / "out", settings, None)
    finally:
        killer.join()
        cluster.shutdown()
    assert lost, "the clip finished before its node could be lost"
    assert record.status == "done", record.error
    assert record.node != lost[0] and record.resumed and record.attempts == 2
    assert_like_dmt_run(clips / "fish", tmp_path / "out" / "fish", SLOW, tmp_path)


def fish_elsewhere(clips: Path, tmp_path: Path):
    """The fish clip's job, and the same job with its video at a path this machine lacks."""
    import dataclasses

    (job,) = [j for j in read_jobs(clips, run_options(FAST)) if j.name == "fish"]
    return job, dataclasses.replace(job, inputs={"video": tmp_path / "on-the-driver" / "fish"})


def test_without_shipped_inputs_a_missing_file_is_one_line(clips, tmp_path) -> None:
    """--shared-files sends no copies: a worker that lacks the file says so and what to do."""
    from dmt_plugins.commands.batch.worker import run_clip

    _, elsewhere = fish_elsewhere(clips, tmp_path)
    result = run_clip(elsewhere, {}, 1, tmp_path / "scratch")
    assert result.status == "failed" and "was not shipped (--shared-files)" in result.error
    assert not any((tmp_path / "scratch").iterdir())


def test_inputs_the_worker_cannot_see_travel_as_bytes(clips, tmp_path) -> None:
    """No shared filesystem: a worker that does not have the clip's path runs the copy shipped
    with the task, and names the user's path in its errors."""
    import dataclasses

    from dmt_plugins.commands.batch.transport import pack
    from dmt_plugins.commands.batch.worker import run_clip

    job, elsewhere = fish_elsewhere(clips, tmp_path)
    packed = {"video": pack(job.inputs["video"])}
    result = run_clip(elsewhere, packed, 1, tmp_path / "scratch")
    assert result.status == "done" and "animation.dmt" in result.files
    assert not any((tmp_path / "scratch").iterdir())  # the clip's folder goes after success
    (broken,) = [j for j in read_jobs(clips, run_options(FAST)) if j.name == "broken"]
    gone = dataclasses.replace(broken, inputs={"video": tmp_path / "user" / "broken.mp4"})
    failed = run_clip(gone, {"video": pack(broken.inputs["video"])}, 1, tmp_path / "scratch")
    assert failed.status == "failed" and str(tmp_path / "user" / "broken.mp4") in failed.error


def test_the_driver_submits_only_a_few_clips_ahead(clips, tmp_path) -> None:
    """With max_in_flight 1 the clips go one at a time (the driver holds one clip's bytes)."""
    from dmt_plugins.commands.batch.driver import BatchSettings, run_batch

    jobs = [j for j in read_jobs(clips, run_options(FAST)) if j.name != "broken"]
    seen: list[int] = []
    settings = BatchSettings(max_in_flight=1, report=False)
    records = run_batch(jobs, tmp_path / "out", settings, lambda c, _: seen.append(c["running"]))
    assert [r.status for r in records] == ["done", "done"] and max(seen) == 1


def test_embedded_workers_run_at_the_users_priority() -> None:
    """The embedded Ray's workers run at the niceness of the user's own process (Ray's default
    is 15, where any busy program on the machine starves the clips)."""
    from dmt_plugins.commands.batch.cluster import ray_session

    with ray_session(None) as ray:
        niceness = ray.get(ray.remote(lambda: os.nice(0)).remote())
    assert niceness == os.nice(0)


def test_embedded_ray_is_always_a_new_local_instance() -> None:
    """No --address: never the cluster Ray's own file names (a dead one a killed run left)."""
    from dmt_plugins.commands.batch.cluster import _connect

    calls = []

    class FakeRay:
        def init(self, **options):
            calls.append(options)

    _connect(FakeRay(), None)
    assert calls[0]["address"] == "local" and calls[0]["num_cpus"] == os.cpu_count()


def test_a_clips_torch_threads_follow_its_cpus_unless_it_sets_them(tmp_path: Path) -> None:
    """``--cpus-per-clip`` gives each clip's run its torch threads; a clip's own option or its
    config file's ``[run]`` table wins."""
    from dmt_plugins.commands.batch.manifest import ClipJob

    video = {"video": tmp_path / "clip.mp4"}
    assert ClipJob("a", video).selection(threads=4).config.threads == 4
    assert ClipJob("a", video).selection().config.threads == 0
    own = ClipJob("a", video, given={"run": {"threads": 2}})
    assert own.selection(threads=4).config.threads == 2
    configured = ClipJob("a", video, config={"run": {"threads": 3}})
    assert configured.selection(threads=4).config.threads == 3
