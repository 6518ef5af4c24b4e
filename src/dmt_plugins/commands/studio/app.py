"""The studio's web application: a Starlette app over a :class:`Workspace` and its runs.

Every endpoint answers JSON (or the picture it names); a user's mistake is a 400 with
``{"error": "one line"}``, a missing thing a 404, and the server keeps serving whatever a run
does. Every request passes :mod:`dmt_plugins.commands.studio.guard` first (its Host, its token,
and for changes its origin and content type). The page is served from this package and requests
nothing but this server.
"""

from __future__ import annotations

import base64
import io
import json
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from dmt_core.errors import DmtError, InputError
from dmt_core.pipeline.output.run_folder import ANIMATION_NAME, MASKS_NAME, RECORD_NAME
from dmt_plugins.commands.studio import bodies, live, masks
from dmt_plugins.commands.studio.guard import Guard, GuardSettings
from dmt_plugins.commands.studio.jobs import Runs
from dmt_plugins.commands.studio.workspace import NotFound, Workspace

PAGE = Path(__file__).with_name("page")
#: The measures two runs are compared by (docs/metrics.md).
COMPARED = ("edge_chamfer_video", "jitter_video", "seam_ratio")


def create_app(
    workspace: Workspace,
    token: str | None = None,
    runs: Runs | None = None,
    hosts: tuple[str, ...] = (),
):
    """The ASGI app behind its :class:`~dmt_plugins.commands.studio.guard.Guard`: ``token`` required
    on every request (None: none asked); ``hosts``: Host names served besides the loopback ones
    and IP literals."""
    from starlette.applications import Starlette
    from starlette.middleware import Middleware
    from starlette.routing import Mount, Route
    from starlette.staticfiles import StaticFiles

    runs = runs or Runs(workspace.work, reopen=workspace.open)
    api = Api(workspace, runs)
    routes = [
        Route("/", api.page),
        Route("/api/clips", api.clips),
        Route("/api/clips/open", api.open_clip, methods=["POST"]),
        Route("/api/clips/upload", api.upload, methods=["POST"]),
        Route("/api/clips/{clip}/frames/{frame:int}.jpg", api.frame),
        Route("/api/clips/{clip}/masks/{frame:int}.png", api.mask),
        Route("/api/clips/{clip}/select", api.select, methods=["POST"]),
        Route("/api/clips/{clip}/correct", api.correct, methods=["POST"]),
        Route("/api/clips/{clip}/masking", api.masking),
        Route("/api/clips/{clip}/masking/cancel", api.cancel_masking, methods=["POST"]),
        Route("/api/runs", api.runs_list),
        Route("/api/compare", api.compare),
        Route("/api/runs/new", api.new_run, methods=["POST"]),
        Route("/api/runs/{run}", api.run_state),
        Route("/api/runs/{run}/sketch.svg", api.sketch),
        Route("/api/runs/{run}/stop", api.stop, methods=["POST"]),
        Route("/api/runs/{run}/resume", api.resume, methods=["POST"]),
        Route("/api/runs/{run}/export", api.export, methods=["POST"]),
        Route("/api/runs/{run}/files/{name}", api.file),
        Route("/api/runs/{run}/report", api.report),
        Mount("/static", StaticFiles(directory=PAGE), name="static"),
    ]
    settings = GuardSettings(token, frozenset(h.lower() for h in hosts))
    middleware = [Middleware(Guard, settings=settings)]
    return Starlette(
        routes=routes,
        middleware=middleware,
        lifespan=_closing(runs),
        exception_handlers={DmtError: _refused},
    )


def _closing(runs: Runs):
    """The app's lifespan: on shutdown the running run stops and checkpoints."""
    import contextlib

    @contextlib.asynccontextmanager
    async def lifespan(app: Any):
        yield
        from starlette.concurrency import run_in_threadpool

        await run_in_threadpool(runs.close)

    return lifespan


async def _refused(request: Any, error: Exception):
    from starlette.responses import JSONResponse

    status = 404 if isinstance(error, NotFound) else 400
    return JSONResponse({"error": str(error)}, status)


class Api:
    """The endpoints (see :func:`create_app` for their routes)."""

    def __init__(self, workspace: Workspace, runs: Runs) -> None:
        self.workspace, self.runs = workspace, runs
        self._live = live.LivePictures()
        self._final = live.LivePictures(live.final_svg, once=True)
        self._measures: dict[str, dict[str, Any]] = {}

    async def page(self, request: Any):
        from starlette.responses import FileResponse

        return FileResponse(PAGE / "index.html")

    async def clips(self, request: Any):
        from starlette.responses import JSONResponse

        opened = [clip.describe() for clip in self.workspace.clips.values()]
        return JSONResponse({"available": self.workspace.listing(), "open": opened})

    async def open_clip(self, request: Any):
        from starlette.responses import JSONResponse

        body = await bodies.read_json(request)
        path = bodies.text(bodies.required(body, "path"), "path")
        return JSONResponse(self.workspace.open(path).describe())

    async def upload(self, request: Any):
        from starlette.responses import JSONResponse

        name = Path(request.query_params.get("name", "upload.mp4")).name
        suffix = Path(name).suffix.lower()
        from dmt_core.data.video import VIDEO_SUFFIXES

        if suffix not in VIDEO_SUFFIXES:
            raise InputError(f"{name!r} is not a video file ({', '.join(sorted(VIDEO_SUFFIXES))})")
        declared = int(request.headers.get("content-length", "0") or 0)
        limit = self.workspace.max_upload_bytes
        if declared > limit:
            raise InputError(f"the upload is {declared} bytes, over the limit of {limit}")
        self.workspace.uploads.mkdir(parents=True, exist_ok=True)
        target = self.workspace.uploads / f"{uuid.uuid4().hex[:12]}{suffix}"
        size = 0
        try:
            with target.open("wb") as out:
                async for chunk in request.stream():
                    size += len(chunk)
                    if size > limit:
                        raise InputError(f"the upload is over the limit of {limit} bytes")
                    out.write(chunk)
            clip = self.workspace.open(str(target))
        except Exception:
            target.unlink(missing_ok=True)
            raise
        return JSONResponse(clip.describe())

    async def frame(self, request: Any):
        import cv2
        from starlette.responses import Response

        clip = self.workspace.clip(request.path_params["clip"])
        index = request.path_params["frame"]
        if not 0 <= index < len(clip.video):
            raise InputError(f"frame {index} is not in the clip (0-{len(clip.video) - 1})")
        image = _fitted(clip.video.frame(index), request)
        _, data = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        return Response(data.tobytes(), media_type="image/jpeg")

    async def mask(self, request: Any):
        import cv2
        from starlette.responses import Response

        clip = self.workspace.clip(request.path_params["clip"])
        frame = request.path_params["frame"]
        mask = masks.load_mask(clip, frame)
        view = request.query_params.get("view", "mask")
        if view == "mask":  # white on black, what the runs read
            shown = mask.astype(np.uint8) * 255
        elif view == "tint":  # the object tinted, the rest transparent (over the frame)
            shown = np.zeros((*mask.shape, 4), np.uint8)
            shown[mask] = (255, 120, 0, 120)  # BGRA
        elif view == "overlay":  # the frame with the object tinted (the strip's thumbnails)
            picture = cv2.cvtColor(clip.video.frame(frame), cv2.COLOR_RGB2BGR).astype(float)
            picture[mask] = 0.5 * picture[mask] + 0.5 * np.array([255.0, 120.0, 0.0])
            picture[~mask] *= 0.55
            shown = picture.astype(np.uint8)
        else:
            raise InputError(f"view {view!r} is not mask, tint or overlay")
        _, data = cv2.imencode(".png", _fitted(shown, request))
        return Response(data.tobytes(), media_type="image/png")

    async def select(self, request: Any):
        from starlette.concurrency import run_in_threadpool
        from starlette.responses import JSONResponse

        clip = self.workspace.clip(request.path_params["clip"])
        body = await bodies.read_json(request)
        frame = bodies.integer(bodies.required(body, "frame"), "frame")
        box = bodies.numbers(bodies.required(body, "box"), "box", 4)
        points = bodies.points(body.get("points", []))
        found = await run_in_threadpool(masks.select, clip, frame, box, points, clip.note_masking)
        return JSONResponse(found)

    async def correct(self, request: Any):
        from starlette.concurrency import run_in_threadpool
        from starlette.responses import JSONResponse

        clip = self.workspace.clip(request.path_params["clip"])
        body = await bodies.read_json(request)
        frame = bodies.integer(bodies.required(body, "frame"), "frame")
        if "mask" in body:  # a brushed mask, as a PNG data URL
            mask = _decoded_mask(
                bodies.text(body["mask"], "mask", bodies.MAX_JSON_BYTES), clip.video.size
            )
        else:
            points = bodies.points(bodies.required(body, "points"))
            mask = await run_in_threadpool(masks.corrected_by_clicks, clip, frame, points)
        found = await run_in_threadpool(masks.correct, clip, frame, mask, clip.note_masking)
        return JSONResponse(found)

    async def cancel_masking(self, request: Any):
        """Stop the masks being made for the clip (its select or correct request then answers
        with the one-line error that they were cancelled)."""
        from starlette.responses import JSONResponse

        masks.cancel(self.workspace.clip(request.path_params["clip"]))
        return JSONResponse({"cancelled": True})

    async def masking(self, request: Any):
        """How far the clip's masks being made have got (poll it while a select or correct
        request is answered)."""
        from starlette.responses import JSONResponse

        return JSONResponse(self.workspace.clip(request.path_params["clip"]).masking)

    async def runs_list(self, request: Any):
        from starlette.responses import JSONResponse

        return JSONResponse({"runs": [run.describe() for run in self.runs.runs.values()]})

    async def new_run(self, request: Any):
        from starlette.responses import JSONResponse

        body = await bodies.read_json(request)
        clip = self.workspace.clip(bodies.text(bodies.required(body, "clip"), "clip", 64))
        options = body.get("options", {})
        if not isinstance(options, dict):
            raise InputError("options must be an object of dmt run settings")
        return JSONResponse(self.runs.submit(clip, options).describe())

    async def compare(self, request: Any):
        """Finished runs' measures side by side (``?runs=A,B``): edge chamfer, jitter and
        seam in video pixels (docs/metrics.md), the last loss and the run's time."""
        from starlette.concurrency import run_in_threadpool
        from starlette.responses import JSONResponse

        keys = [k for k in request.query_params.get("runs", "").split(",") if k]
        if len(keys) < 2:
            raise InputError("compare needs two runs or more: ?runs=run-001,run-002")
        rows = [await run_in_threadpool(self._measured, self.runs.get(key)) for key in keys]
        return JSONResponse({"runs": rows})

    def _measured(self, run: Any) -> dict[str, Any]:
        cached = self._measures.get(run.id)
        if cached is not None:
            return cached
        if run.state != "done":
            raise InputError(f"{run.id} is {run.state}; compare finished runs")
        from dmt_core import SketchAnimation, get_plugin
        from dmt_core.evaluation.evaluate import evaluate
        from dmt_core.pipeline.output.run_folder import load_canvas_masks

        record = json.loads((run.folder / RECORD_NAME).read_text())
        canvas_masks, _ = load_canvas_masks(run.folder / MASKS_NAME)
        scored = evaluate(
            SketchAnimation.load(run.folder / ANIMATION_NAME),
            run.clip.video,
            get_plugin("rasterizer", "soft"),
            record=record,
            canvas_masks=canvas_masks,
        ).as_dict()
        row = {
            "id": run.id,
            "clip": run.clip.name,
            "options": run.options,
            **{key: scored[key] for key in COMPARED},
            "loss": run.losses[-1] if run.losses else None,
            "seconds": record["timings"]["total_s"],
        }
        self._measures[run.id] = row
        return row

    async def run_state(self, request: Any):
        from starlette.responses import JSONResponse

        return JSONResponse(self.runs.get(request.path_params["run"]).describe())

    async def stop(self, request: Any):
        from starlette.responses import JSONResponse

        run = self.runs.get(request.path_params["run"])
        run.stop_asked.set()
        return JSONResponse(run.describe())

    async def resume(self, request: Any):
        from starlette.responses import JSONResponse

        run = self.runs.get(request.path_params["run"])
        body = await bodies.read_json(request, empty_ok=True)
        options = bodies.mapping(body.get("options", {}), "options")
        return JSONResponse(self.runs.resume(run, options).describe())

    async def sketch(self, request: Any):
        """The run's sketch as an animated SVG: as it stands while it optimises (a cheap
        picture of the latest snapshot, :mod:`~dmt_plugins.commands.studio.live`), else its
        result."""
        from starlette.concurrency import run_in_threadpool
        from starlette.responses import Response

        run = self.runs.get(request.path_params["run"])
        taken = run.snapshot
        result = run.folder / ANIMATION_NAME
        if taken is not None:
            data = await run_in_threadpool(self._live.picture, run.id, taken)
        elif result.is_file():
            from dmt_core import SketchAnimation

            def finished() -> Any:
                return SketchAnimation.load(result)

            found = await run_in_threadpool(self._final.picture, run.id, finished)
            data = found or self._live.last(run.id)  # the fitted one is being drawn
        else:
            data = self._live.last(run.id)  # stopped: the sketch as it was last drawn
            if data is None:
                raise DmtError(f"no sketch of {run.id} yet ({run.state})")
        return Response(
            data or live.blank_svg(),
            media_type="image/svg+xml",
            headers={"Cache-Control": "no-store"},
        )

    async def export(self, request: Any):
        from starlette.concurrency import run_in_threadpool
        from starlette.responses import JSONResponse

        run = self.runs.get(request.path_params["run"])
        body = await bodies.read_json(request)
        exporter = bodies.text(bodies.required(body, "exporter"), "exporter", 64)
        name = _exported(run.folder, exporter, bodies.mapping(body.get("options", {}), "options"))
        written = await run_in_threadpool(name)
        return JSONResponse(
            {"file": written.name, "url": f"/api/runs/{run.id}/files/{written.name}"}
        )

    async def report(self, request: Any):
        """The run's ``dmt report`` page (one offline HTML file), written once."""
        from starlette.concurrency import run_in_threadpool
        from starlette.responses import FileResponse

        from dmt_core.evaluation.run_report import write_report

        run = self.runs.get(request.path_params["run"])
        if run.state != "done":
            raise InputError(f"{run.id} is {run.state}; its report comes when it is done")
        page = run.folder / "report.html"
        if not page.is_file():
            await run_in_threadpool(write_report, run.folder, run.clip.path)
        return FileResponse(page, media_type="text/html")

    async def file(self, request: Any):
        from starlette.responses import FileResponse

        run = self.runs.get(request.path_params["run"])
        name = Path(request.path_params["name"]).name
        path = (run.folder / "exports" / name).resolve()
        if not path.is_relative_to(run.folder.resolve()) or not path.is_file():
            raise NotFound(f"no file {name!r} in {run.id}'s exports")
        return FileResponse(path, filename=name)


def _fitted(image: np.ndarray, request: Any) -> np.ndarray:
    """``image`` scaled to the request's ``?width=`` (at most its own)."""
    import cv2

    width = int(request.query_params.get("width", 0) or 0)
    if not 0 < width < image.shape[1]:
        return image
    height = max(1, round(image.shape[0] * width / image.shape[1]))
    return cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)


def _decoded_mask(data_url: str, size: tuple[int, int]) -> np.ndarray:
    """A brushed mask (a PNG data URL, any colour on transparent or black) as (H, W) bool,
    scaled to the clip's ``size``."""
    from PIL import Image

    try:
        encoded = data_url.split(",", 1)[1] if data_url.startswith("data:") else data_url
        image = Image.open(io.BytesIO(base64.b64decode(encoded))).convert("RGBA")
    except Exception:
        raise InputError("the mask is not a PNG image (a data URL of the painted frame)") from None
    image = image.resize(size, Image.Resampling.NEAREST)
    rgba = np.asarray(image)
    return (rgba[..., 3] > 127) & (rgba[..., :3].max(axis=-1) > 127)


def _exported(folder: Path, exporter: str, options: dict[str, Any]):
    """A function writing the run's animation through ``exporter`` with ``options`` into
    ``folder/exports``; checks the exporter and options now (unknown ones refused)."""
    from dmt_core import SketchAnimation, get_plugin
    from dmt_core.pipeline.output.export import export_animation

    if not isinstance(options, dict):
        raise InputError("export options must be an object of the exporter's options")
    plugin = get_plugin("exporter", exporter, **options)
    if not plugin.suffix:
        raise InputError(f"the {exporter} exporter writes a folder; export it with dmt export")
    plugin.validate()
    source = folder / ANIMATION_NAME
    if not source.is_file():
        raise InputError("the run has no animation yet; export it once it is done")

    def write() -> Path:
        target = folder / "exports" / f"{plugin.stem}{plugin.suffix}"
        target.parent.mkdir(parents=True, exist_ok=True)
        animation = SketchAnimation.load(source)
        return export_animation(animation, [plugin], [target], force=True)[0]

    return write
