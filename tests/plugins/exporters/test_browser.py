"""Exports played by real clients: Lottie in lottie-web, animated SVG in Chromium's SMIL,
dotLottie in LottieFiles' dotlottie-web (ThorVG compiled to WebAssembly).

Needs Debian's ``chromium`` and the npm packages in tests/web (``make test`` installs them where
it can); without them these tests skip and say why.
"""

from __future__ import annotations

import dataclasses
import functools
import http.server
import json
import shutil
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from dmt_core.testing import samples
from dmt_plugins.exporters.dotlottie import DotLottieExporter
from dmt_plugins.exporters.frame_based import sample
from dmt_plugins.exporters.lottie import LottieExporter
from dmt_plugins.exporters.svg import AnimatedSvgExporter
from tests.plugins.exporters.test_exporters import iou, skia_frame
from tests.plugins.exporters.test_reveal import REVEAL, SHOWN, check_reveal, reveal_animation
from tests.plugins.exporters.test_style import SIZE, STYLED, bars, check_styled, rgb_over_white
from tests.support import WEB

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
LOTTIE_JS = WEB / "node_modules/lottie-web/build/player/lottie.min.js"
DOTLOTTIE_WEB = WEB / "node_modules/@lottiefiles/dotlottie-web/dist"
READY = (
    CHROMIUM
    and shutil.which("node")
    and LOTTIE_JS.exists()
    and (WEB / "node_modules/playwright-core").exists()
)
pytestmark = pytest.mark.skipif(
    not READY,
    reason="playing the SVG and Lottie exports in a real browser is not checked here: it needs "
    "Debian's chromium and `npm install` in tests/web (make test tries both)",
)
FPS = 10
FRAMES = (2, 6, 9)


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory):
    root = tmp_path_factory.mktemp("web")
    thin = samples.sample_animation(
        strokes=8, degree=6, canvas_size=(200, 160), duration=1.0, fps=6
    )
    animation = dataclasses.replace(thin, widths=thin.widths * 2)
    LottieExporter().export(animation, root / "a.json", FPS)
    AnimatedSvgExporter(AnimatedSvgExporter.Options(precision=3)).export(
        animation, root / "a.svg", FPS
    )
    discrete = AnimatedSvgExporter.Options(precision=3, tolerance=0)
    AnimatedSvgExporter(discrete).export(animation, root / "d.svg", FPS)
    DotLottieExporter().export(animation, root / "a.lottie", FPS)
    drawn = reveal_animation()
    for name, options in (("reveal", REVEAL), ("plain", {})):
        LottieExporter(LottieExporter.Options(**options)).export(drawn, root / f"{name}.json", FPS)
        AnimatedSvgExporter(AnimatedSvgExporter.Options(**options)).export(
            drawn, root / f"{name}.svg", FPS
        )
    AnimatedSvgExporter(AnimatedSvgExporter.Options(**STYLED)).export(bars(), root / "bars.svg", 4)
    looped = samples.loop_animation(fps=FPS)
    LottieExporter().export(looped, root / "loop.json", FPS)
    AnimatedSvgExporter().export(looped, root / "loop.svg", FPS)
    shutil.copy(LOTTIE_JS, root / "lottie.min.js")
    shutil.copy(WEB / "player.html", root / "player.html")
    if (DOTLOTTIE_WEB / "index.js").exists():
        shutil.copy(DOTLOTTIE_WEB / "index.js", root / "dotlottie-web.js")
        shutil.copy(DOTLOTTIE_WEB / "dotlottie-player.wasm", root / "dotlottie-player.wasm")
        shutil.copy(WEB / "dotlottie.html", root / "dotlottie.html")
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(root))
    handler.log_message = lambda *args: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield root, f"http://127.0.0.1:{server.server_address[1]}", animation
    server.shutdown()


def shoot(root: Path, width: int, height: int, shots: list[dict]) -> None:
    spec = root / "spec.json"
    spec.write_text(
        json.dumps({"chromium": CHROMIUM, "width": width, "height": height, "shots": shots})
    )
    result = subprocess.run(
        ["node", str(WEB / "shoot.js"), str(spec)],
        capture_output=True,
        text=True,
        timeout=180,
        cwd=WEB,
    )
    assert result.returncode == 0, result.stderr[-2000:]


def check(path: Path, animation, k: int) -> None:
    sampled = sample(animation, FPS)
    shot = np.asarray(Image.open(path).convert("L"), dtype=np.float64)
    truth = skia_frame(sampled.points[k], sampled.widths[k], animation.canvas_size)
    neighbour = skia_frame(sampled.points[k - 1], sampled.widths[k - 1], animation.canvas_size)
    same, other = iou(shot, truth), iou(shot, neighbour)
    assert same >= 0.95, (path.name, same)
    assert other < same - 0.1, (path.name, same, other)  # the right frame, not a neighbour


def check_player_page(served, page: str, src: str) -> None:
    """Shoot ``page`` (a player page taking src, frame, w, h) at every frame of FRAMES and check
    each shot."""
    root, url, animation = served
    width, height = animation.canvas_size
    shots = [
        {
            "url": f"{url}/{page}?src={src}&frame={k}&w={width}&h={height}",
            "out": str(root / f"{src}{k}.png"),
        }
        for k in FRAMES
    ]
    shoot(root, width, height, shots)
    for k in FRAMES:
        check(root / f"{src}{k}.png", animation, k)


def test_lottie_plays_in_lottie_web(served) -> None:
    check_player_page(served, "player.html", "a.json")


@pytest.mark.skipif(
    not (DOTLOTTIE_WEB / "index.js").exists(),
    reason="needs npm's @lottiefiles/dotlottie-web in tests/web",
)
def test_dotlottie_plays_in_dotlottie_web(served) -> None:
    check_player_page(served, "dotlottie.html", "a.lottie")


@pytest.mark.parametrize(
    ("name", "offset"), [("a.svg", 0.0), ("d.svg", 0.5)], ids=["spline", "discrete"]
)
def test_animated_svg_plays_in_chromium(served, name: str, offset: float) -> None:
    """The fitted keyframes (spline: frame k at k / fps exactly) and one discrete keyframe a
    frame (tolerance 0; seeked to the middle of a frame, whose exact start may show the one
    before)."""
    root, url, animation = served
    width, height = animation.canvas_size
    shots = [
        {"url": f"{url}/{name}", "seek": (k + offset) / FPS, "out": str(root / f"svg{k}.png")}
        for k in FRAMES
    ]
    shoot(root, width, height, shots)
    for k in FRAMES:
        check(root / f"svg{k}.png", animation, k)


def test_loops_play_through_their_seam_in_chromium(served) -> None:
    """A loop's last frame in lottie-web and its SVG in Chromium between the last frame and
    the restart: on the way to the first frame, not the last one held."""
    root, url, _ = served
    drawn = reveal_animation()
    for name, options in (("reveal", REVEAL), ("plain", {})):
        LottieExporter(LottieExporter.Options(**options)).export(drawn, root / f"{name}.json", FPS)
        AnimatedSvgExporter(AnimatedSvgExporter.Options(**options)).export(
            drawn, root / f"{name}.svg", FPS
        )
    looped = samples.loop_animation(fps=FPS)
    width, height = looped.canvas_size
    last = looped.num_frames_at(FPS) - 1
    shoot(
        root,
        width,
        height,
        [
            {
                "url": f"{url}/player.html?src=loop.json&frame={last}&w={width}&h={height}",
                "out": str(root / "loop-last.png"),
            },
            {"url": f"{url}/loop.svg", "seek": (last + 0.5) / FPS, "out": str(root / "seam.png")},
        ],
    )
    sampled = sample(looped, FPS)
    last_shot = np.asarray(Image.open(root / "loop-last.png").convert("L"), dtype=np.float64)
    truth = skia_frame(sampled.points[last], sampled.widths[last], looped.canvas_size)
    assert iou(last_shot, truth) >= 0.95
    seam = np.asarray(Image.open(root / "seam.png").convert("L"), dtype=np.float64)
    midway = looped.control_points(np.array([(last + 0.5) / (last + 1)]))[0]
    exact = skia_frame(midway, sampled.widths[last], looped.canvas_size)
    assert iou(seam, exact) > iou(seam, truth) + 0.1


def test_strokes_draw_themselves_on_in_chromium(served) -> None:
    """The draw-on reveal in lottie-web (trim paths) and Chromium's SMIL (dash offsets)."""
    root, url, _ = served
    width, height = reveal_animation().canvas_size
    shots, shown = [], {}
    for name in ("reveal", "plain"):
        for k in SHOWN:
            shots += [
                {
                    "url": f"{url}/player.html?src={name}.json&frame={k}&w={width}&h={height}",
                    "out": str(root / f"{name}-lottie{k}.png"),
                },
                {
                    "url": f"{url}/{name}.svg",
                    "seek": k / FPS,
                    "out": str(root / f"{name}-svg{k}.png"),
                },
            ]
    shoot(root, width, height, shots)
    for player in ("lottie", "svg"):
        for name in ("reveal", "plain"):
            shown[name] = {
                k: np.asarray(
                    Image.open(root / f"{name}-{player}{k}.png").convert("L"), dtype=np.float64
                )
                for k in SHOWN
            }
        check_reveal(shown["reveal"], shown["plain"], f"chromium {player}")


def test_chromium_draws_the_svg_in_its_style(served) -> None:
    root, url, _ = served
    shoot(root, *SIZE, [{"url": f"{url}/bars.svg", "seek": 0.0, "out": str(root / "bars.png")}])
    check_styled(rgb_over_white(Image.open(root / "bars.png")), "chromium svg")
