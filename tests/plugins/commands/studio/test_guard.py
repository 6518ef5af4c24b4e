"""The studio's guard (issue 43): a rebinding Host, a missing token and a cross-site change are
refused on every route with one line, and change nothing; the page's own requests pass."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from dmt_core.testing import samples

pytest.importorskip("starlette", reason="pip install 'dmt-sketch[studio]'")
pytest.importorskip("httpx2", reason="pip install 'dmt-sketch[studio]'")

from starlette.routing import Route
from starlette.testclient import TestClient

from dmt_plugins.commands.studio.app import create_app
from dmt_plugins.commands.studio.guard import COOKIE, GuardSettings, allowed_host, host_name
from dmt_plugins.commands.studio.workspace import Workspace

TOKEN = "s3cret-token"
LOCAL = "http://127.0.0.1:8765"
#: A page of another site, whose name re-binds to 127.0.0.1.
REBOUND = {"Host": "attacker.example:8765"}


@pytest.fixture
def guarded(tmp_path: Path):
    clips = tmp_path / "clips"
    samples.write_demo_clip(clips / "fish", frames=6, size=64)
    app = create_app(Workspace([clips], tmp_path / "work"), token=TOKEN, hosts=("studio.lan",))
    with TestClient(app, base_url=LOCAL) as client:
        yield client, app, tmp_path / "work"


def every_route(app) -> list[tuple[str, str]]:
    """(method, path) of each API route and the page, its parameters filled in."""
    found = []
    for route in app.routes:
        if not isinstance(route, Route):
            continue
        path = re.sub(r"\{(\w+)(:\w+)?\}", lambda m: "0" if m.group(2) else "x", route.path)
        method = "POST" if "POST" in (route.methods or ()) else "GET"
        found.append((method, path))
    return found


def left_behind(work: Path) -> list[Path]:
    return sorted(p for p in work.rglob("*") if p.is_file()) if work.exists() else []


def test_host_names(tmp_path: Path) -> None:
    assert host_name("[::1]:8765") == "::1" and host_name("LocalHost:80") == "localhost"
    assert host_name("127.0.0.1") == "127.0.0.1" and host_name("::1") == "::1"
    settings = GuardSettings(hosts=frozenset({"studio.lan"}))
    for name in ("localhost", "127.0.0.1", "::1", "192.168.1.5", "studio.lan"):
        assert allowed_host(name, settings), name
    for name in ("attacker.example", "localhost.attacker.example", "127.0.0.1.nip.io", ""):
        assert not allowed_host(name, settings), name


def test_every_route_refuses_a_rebinding_host_a_missing_token_and_a_cross_site_post(
    guarded,
) -> None:
    client, app, work = guarded
    routes = every_route(app)
    assert len(routes) >= 20
    token = {"X-Dmt-Token": TOKEN}
    for method, path in routes:
        for headers, said in (
            ({**REBOUND, **token}, "is not this studio's"),
            ({}, "needs its token"),
        ):
            answer = client.request(method, path, headers=headers, json={"path": "fish"})
            assert answer.status_code == 403, (method, path, headers)
            assert said in answer.json()["error"] and "\n" not in answer.json()["error"]
        if method == "POST":  # a page elsewhere posting text/plain (no preflight), with the token
            plain = {**token, "Content-Type": "text/plain", "Origin": "http://attacker.example"}
            answer = client.post(path, content=b'{"path": "fish"}', headers=plain)
            assert answer.status_code == 403, path
            assert "must be sent as" in answer.json()["error"]
            answer = client.post(
                path, json={"path": "fish"}, headers={**token, "Origin": "http://attacker.example"}
            )
            assert answer.status_code == 403 and "cross-site" in answer.json()["error"], path
    assert left_behind(work) == []  # nothing opened, masked, uploaded or run


def test_the_pages_own_requests_pass_and_the_first_load_keeps_the_token(guarded) -> None:
    client, _, _ = guarded
    page = client.get(f"/?token={TOKEN}")
    assert page.status_code == 200 and "dmt studio" in page.text
    cookie = page.headers["set-cookie"]
    assert f"{COOKIE}={TOKEN}" in cookie and "SameSite=Strict" in cookie and "HttpOnly" in cookie
    # Later requests carry the cookie (the client keeps it, as a browser does).
    assert client.get("/api/clips").status_code == 200
    same_origin = {"Origin": LOCAL, "X-Dmt-Token": TOKEN}
    opened = client.post("/api/clips/open", json={"path": "fish/frames"}, headers=same_origin)
    assert opened.status_code == 200, opened.text
    unknown = client.get("/api/clips/nope/frames/0.jpg")
    assert unknown.status_code == 404 and "no clip 'nope'" in unknown.json()["error"]
    by_name = client.get("/api/clips", headers={"Host": "studio.lan:8765"})
    assert by_name.status_code == 200  # --allow-host studio.lan
    referred = client.post(
        "/api/clips/open", json={"path": "fish/frames"}, headers={"Referer": f"{LOCAL}/?token=x"}
    )
    assert referred.status_code == 200


def test_without_a_token_the_host_and_origin_are_still_checked(tmp_path: Path) -> None:
    (tmp_path / "clips").mkdir()
    app = create_app(Workspace([tmp_path / "clips"], tmp_path / "work"))
    with TestClient(app, base_url=LOCAL) as client:
        assert client.get("/api/clips").status_code == 200
        assert client.get("/api/clips", headers=REBOUND).status_code == 403
        answer = client.post(
            "/api/clips/open", content=b"{}", headers={"Content-Type": "text/plain"}
        )
        assert answer.status_code == 403


MALFORMED = [
    b"[]",
    b"null",
    b'"text"',
    b"{",
    b'{"frame": 0, "box": "abc"}',
    b'{"frame": 0, "box": []}',
    b'{"frame": 0, "box": null}',
    b'{"frame": 0, "box": [1, 2, 3, 4], "points": [["a"]]}',
    b'{"frame": "0", "box": [1, 2, 3, 4]}',
    b'{"frame": 1e308, "box": [1, 2, 3, 4]}',
    b'{"frame": -1, "box": [1, 2, 3, 4]}',
    b'{"frame": 99999, "box": [1, 2, 3, 4]}',
    b'{"frame": 0, "box": [1, 2, 3, 4], "points": [[1, 2, 7]]}',
    b'{"box": [1, 2, 3, 4]}',
    b'{"frame": 0, "points": {"x": 1}}',
    b'{"frame": 0, "mask": 5}',
    b'{"path": ["fish"]}',
    b'{"path": ""}',
    b'{"clip": 3}',
    b'{"exporter": null}',
    b'{"options": []}',
    b'{"path": "' + b"x" * 10000 + b'"}',
]


def test_malformed_bodies_are_one_line_4xx_on_every_post_route(guarded) -> None:
    client, app, _ = guarded
    headers = {"X-Dmt-Token": TOKEN, "Content-Type": "application/json"}
    clip = client.post("/api/clips/open", json={"path": "fish/frames"}, headers=headers).json()
    posts = [
        path.replace("/x/", f"/{clip['id']}/")
        for method, path in every_route(app)
        if method == "POST" and "upload" not in path
    ]
    assert len(posts) >= 8
    for path in posts:
        for body in MALFORMED:
            answer = client.post(path, content=body, headers=headers)
            assert 400 <= answer.status_code < 500, (path, body[:60], answer.text[:300])
            error = answer.json()["error"]
            assert error and "\n" not in error and "Traceback" not in error, (path, body[:60])


def test_a_folder_under_a_hidden_folder_lists_its_clips(tmp_path: Path) -> None:
    hidden = tmp_path / ".cache" / "clips"
    samples.write_demo_clip(hidden / "fish", frames=4, size=48)
    (hidden / ".secret").mkdir()
    samples.write_demo_clip(hidden / ".secret" / "other", frames=4, size=48)
    listed = Workspace([hidden], tmp_path / "work").listing()
    assert [entry["path"] for entry in listed] == ["fish/frames"]  # hidden inside: still skipped


def test_the_live_picture_is_drawn_once_at_a_time_and_polls_get_the_last_one(monkeypatch) -> None:
    """While a picture is being drawn, polls get the one before (or nothing yet) at once; a
    new one is drawn only once the last is EVERY seconds old."""
    import threading

    from dmt_plugins.commands.studio import live
    from dmt_plugins.commands.studio.live import LivePictures, blank_svg

    monkeypatch.setattr(live, "EVERY", 3600.0)  # no test depends on the clock

    started, release = threading.Event(), threading.Event()
    drawn = []

    def slow(snapshot):
        drawn.append(snapshot)
        started.set()
        release.wait(10)
        return f"<svg>{snapshot}</svg>".encode()

    pictures = LivePictures(slow)
    worker = threading.Thread(target=pictures.picture, args=("run-001", lambda: 1))
    worker.start()
    assert started.wait(10)
    assert [pictures.picture("run-001", lambda: 2) for _ in range(50)] == [None] * 50
    release.set()
    worker.join(10)
    assert drawn == [1] and pictures.last("run-001") == b"<svg>1</svg>"
    assert pictures.picture("run-001", lambda: 3) == b"<svg>1</svg>"  # under EVERY old
    monkeypatch.setattr(live, "EVERY", 0.0)
    assert pictures.picture("run-001", lambda: 4) == b"<svg>4</svg>"  # old enough: drawn again
    assert blank_svg((4, 3)).startswith(b"<svg")
    once = LivePictures(lambda a: b"final", once=True)
    assert once.picture("run-002", lambda: 0) == b"final" and not once.claim("run-002")


def test_a_server_that_stops_checkpoints_the_running_run(tmp_path: Path) -> None:
    """Shutting down (what Ctrl-C and SIGTERM do to uvicorn) stops the running run at its next
    step, checkpointed, so it can be resumed."""
    import time

    clips = tmp_path / "clips"
    samples.write_demo_clip(clips / "fish", frames=6, size=64)
    from dmt_plugins.commands.studio.jobs import Runs

    workspace = Workspace([clips], tmp_path / "work")
    runs = Runs(workspace.work, reopen=workspace.open, close_wait=900)  # a busy machine is slow
    with TestClient(create_app(workspace, runs=runs), base_url=LOCAL) as client:
        clip = client.post("/api/clips/open", json={"path": "fish/frames"}).json()
        body = {"frame": 0, "box": [5, 15, 55, 50], "points": []}
        assert client.post(f"/api/clips/{clip['id']}/select", json=body).status_code == 200
        options = {"iterations": 100000, "strokes": 3, "size": 64, "fps": 8}
        run = client.post("/api/runs/new", json={"clip": clip["id"], "options": options}).json()
        started = time.monotonic()
        while client.get(f"/api/runs/{run['id']}").json()["iteration"] < 2:
            assert time.monotonic() - started < 900, "the run never started"  # a hang guard
            time.sleep(0.05)
        assert runs.get(run["id"]).state == "running"
    stopped = runs.get(run["id"])  # the server has shut down
    assert stopped.state == "stopped" and stopped.iteration < 100000
    assert (tmp_path / "work" / "runs" / run["id"] / "checkpoint.npz").is_file()


def test_a_body_over_the_limit_is_refused_before_it_is_read(guarded, monkeypatch) -> None:
    from dmt_plugins.commands.studio import bodies

    client, _, work = guarded
    monkeypatch.setattr(bodies, "MAX_JSON_BYTES", 1000)
    big = b'{"path": "' + b"x" * 2000 + b'"}'
    answer = client.post(
        "/api/clips/open",
        content=big,
        headers={"X-Dmt-Token": TOKEN, "Content-Type": "application/json"},
    )
    assert answer.status_code == 400 and "over 1000" in answer.json()["error"]
    assert left_behind(work) == []
