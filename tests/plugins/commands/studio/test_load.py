"""The studio under load and under fuzzed bodies (issue 43): a few hundred concurrent requests on
loopback beside queued runs, and generated JSON on every POST route, are each answered, never
with a 500, an error always one line. Bounded in count; nothing here depends on the clock."""

from __future__ import annotations

import asyncio
import json
import threading
import time
from pathlib import Path

import pytest

from dmt_core.testing import samples

pytest.importorskip("starlette", reason="pip install 'dmt-sketch[studio]'")
pytest.importorskip("uvicorn", reason="pip install 'dmt-sketch[studio]'")
pytest.importorskip("httpx2", reason="pip install 'dmt-sketch[studio]'")

import httpx2 as httpx
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dmt_plugins.commands.studio.app import create_app
from dmt_plugins.commands.studio.workspace import Workspace
from tests.plugins.commands.studio.test_browser import free_port

TOKEN = "load-token"
HEADERS = {"X-Dmt-Token": TOKEN}
JSON = {**HEADERS, "Content-Type": "application/json"}


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory):
    import uvicorn

    root = tmp_path_factory.mktemp("load")
    samples.write_demo_clip(root / "clips" / "fish", frames=10, size=96)
    workspace = Workspace([root / "clips"], root / "work", max_upload_mib=0.05)
    app = create_app(workspace, token=TOKEN)
    port = free_port()
    config = uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning")
    served = uvicorn.Server(config)
    thread = threading.Thread(target=served.run, daemon=True)
    thread.start()
    while not served.started:
        time.sleep(0.05)
    base = f"http://127.0.0.1:{port}"
    with httpx.Client(base_url=base, timeout=600) as client:
        clip = client.post("/api/clips/open", json={"path": "fish/frames"}, headers=JSON).json()
        body = {"frame": 0, "box": [10, 25, 70, 72], "points": [[40, 48, 1]]}
        picked = client.post(f"/api/clips/{clip['id']}/select", json=body, headers=JSON)
        assert picked.status_code == 200, picked.text
    yield base, clip["id"], root
    served.should_exit = True
    thread.join(timeout=30)


def one_line(answer: httpx.Response) -> None:
    assert answer.status_code < 500, (answer.request.url, answer.text[:300])
    if answer.status_code >= 400:
        error = answer.json()["error"]
        assert error and "\n" not in error and "Traceback" not in error, error


def test_hundreds_of_concurrent_requests_beside_queued_runs(server) -> None:
    base, clip, _ = server

    async def burst() -> tuple[list[httpx.Response], list[float]]:
        limits = httpx.Limits(max_connections=64)
        async with httpx.AsyncClient(base_url=base, timeout=600, limits=limits) as client:
            options = {"iterations": 3, "strokes": 3, "size": 32, "fps": 8}
            requests = [
                client.post("/api/runs/new", json={"clip": clip, "options": options}, headers=JSON)
                for _ in range(4)
            ]
            latencies: list[float] = []

            async def timed(path: str) -> httpx.Response:
                began = time.perf_counter()
                answer = await client.get(path, headers=HEADERS)
                latencies.append(time.perf_counter() - began)
                return answer

            requests += [timed(f"/api/clips/{clip}/frames/{k % 12}.jpg") for k in range(160)]
            requests += [
                client.get(f"/api/clips/{clip}/masks/{k % 12}.png?view=tint", headers=HEADERS)
                for k in range(100)
            ]
            requests += [
                client.post(
                    f"/api/clips/upload?name=c{k}.mp4",
                    content=b"x" * 999,
                    headers={**HEADERS, "Content-Type": "video/mp4"},
                )
                for k in range(20)
            ]
            requests += [client.get("/api/runs", headers=HEADERS) for _ in range(20)]
            return list(await asyncio.gather(*requests)), latencies

    answers, latencies = asyncio.run(burst())
    assert len(answers) == 304
    for answer in answers:
        one_line(answer)
    statuses = [a.status_code for a in answers]
    in_clip = sum(k % 12 < 10 for k in range(160)) + sum(k % 12 < 10 for k in range(100))
    assert statuses.count(200) == 4 + in_clip + 20  # frames 10 and 11 and the uploads refused
    latencies.sort()
    print(f"frame request p95 {latencies[int(0.95 * len(latencies))]:.3f} s under the burst")


JSON_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=True)
    | st.text(max_size=40),
    lambda inner: (
        st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=12), inner, max_size=5)
    ),
    max_leaves=12,
)
FIELDS = st.fixed_dictionaries(
    {},
    optional={
        key: JSON_VALUES
        for key in ("frame", "box", "points", "mask", "path", "clip", "options", "exporter")
    },
)


@settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(
    body=st.one_of(FIELDS, JSON_VALUES),
    route=st.sampled_from(
        [
            "/api/clips/open",
            "select",
            "correct",
            "/api/runs/new",
            "/api/runs/run-001/resume",
            "/api/runs/run-001/export",
            "/api/runs/run-001/stop",
            "masking/cancel",
        ]
    ),
)
def test_fuzzed_bodies_on_every_post_route_are_never_a_500(server, body, route) -> None:
    base, clip, root = server
    path = route if route.startswith("/") else f"/api/clips/{clip}/{route}"
    text = json.dumps(body, allow_nan=True)
    with httpx.Client(base_url=base, timeout=600) as client:
        answer = client.post(path, content=text.encode(), headers=JSON)
    one_line(answer)
    uploads = Path(root / "work" / "uploads")
    assert not uploads.exists() or not list(uploads.iterdir())
