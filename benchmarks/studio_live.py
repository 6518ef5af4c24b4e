"""A run watched in the studio against the same run unwatched (issue 43: at most 1.1x).

A real server (uvicorn, loopback, in this process) serves a generated 82-frame clip; the same
150-iteration run is made once to warm up (imports, first encodings: not counted), then twice
unwatched and twice watched (``sketch.svg`` fetched every second, as the page does) in the
order unwatched, watched, watched, unwatched; each run's wall time is taken from its queueing
to its end. Writes ``benchmarks/results/studio_live.json``.

    python benchmarks/studio_live.py [--iterations 150] [--frames 82]
"""

from __future__ import annotations

import argparse
import json
import socket
import tempfile
import threading
import time
from pathlib import Path

RESULTS = Path("benchmarks/results/studio_live.json")


def serve(root: Path, frames: int):
    import uvicorn

    from dmt_core.testing import samples
    from dmt_plugins.commands.studio.app import create_app
    from dmt_plugins.commands.studio.workspace import Workspace

    samples.write_demo_clip(root / "clips" / "fish", frames=frames, size=160)
    app = create_app(Workspace([root / "clips"], root / "work"), token="bench")
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    threading.Thread(target=server.run, daemon=True).start()
    while not server.started:
        time.sleep(0.05)
    return server, f"http://127.0.0.1:{port}"


def one_run(client, clip: str, iterations: int, watched: bool) -> dict:
    options = {"iterations": iterations, "strokes": 16, "size": 224, "fps": 12}
    began = time.perf_counter()
    run = client.post("/api/runs/new", json={"clip": clip, "options": options}).json()
    polls = 0
    while True:
        state = client.get(f"/api/runs/{run['id']}").json()
        if state["state"] in ("done", "failed", "stopped"):
            break
        if watched and state["stage"] == "optimising":
            assert client.get(f"/api/runs/{run['id']}/sketch.svg").status_code == 200
            polls += 1
        time.sleep(1.0)
    return {
        "run": run["id"],
        "watched": watched,
        "state": state["state"],
        "polls": polls,
        "seconds": round(time.perf_counter() - began, 2),
    }


def main() -> None:
    import httpx2 as httpx

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=150)
    parser.add_argument("--frames", type=int, default=82)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        server, base = serve(Path(scratch), args.frames)
        headers = {"X-Dmt-Token": "bench"}
        with httpx.Client(base_url=base, headers=headers, timeout=600) as client:
            clip = client.post("/api/clips/open", json={"path": "fish/frames"}).json()["id"]
            box = {"frame": 0, "box": [15, 40, 120, 120], "points": []}
            assert client.post(f"/api/clips/{clip}/select", json=box).status_code == 200
            one_run(client, clip, args.iterations, False)  # warm-up
            runs = [
                one_run(client, clip, args.iterations, watched)
                for watched in (False, True, True, False)
            ]
        server.should_exit = True
    unwatched = sum(r["seconds"] for r in runs if not r["watched"])
    watched = sum(r["seconds"] for r in runs if r["watched"])
    result = {
        "iterations": args.iterations,
        "frames": args.frames,
        "runs": runs,
        "watched_over_unwatched": round(watched / unwatched, 3),
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
