"""``dmt studio FOLDER... [--host] [--port] [--token | --no-token] [--allow-host NAME]
[--work DIR] [--max-upload-mb N] [--segmenter ENCODER DECODER]``."""

from __future__ import annotations

import ipaddress
import secrets
from pathlib import Path

import click

from dmt_core.errors import DmtError
from dmt_plugins.commands.studio.workspace import MAX_UPLOAD_MIB

#: Seconds a stopping server gives the requests still open (a picture being drawn).
SHUTDOWN_GRACE = 1

INSTALL = "dmt studio needs the studio extra: pip install 'dmt-sketch[studio]'"


def require_server() -> None:
    """Starlette and uvicorn, or a one-line :class:`DmtError` naming the extra to install."""
    try:
        import starlette  # noqa: F401
        import uvicorn  # noqa: F401
    except ImportError:
        raise DmtError(INSTALL) from None


def loopback(host: str) -> bool:
    """Whether ``host`` is this machine only (127.0.0.0/8, ::1, localhost)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@click.command(short_help="A local web studio: masks, live runs, exports (extra: studio).")
@click.argument(
    "folders",
    nargs=-1,
    required=True,
    metavar="FOLDER...",
    type=click.Path(exists=True, file_okay=False, path_type=Path),
)
@click.option(
    "--host",
    default="127.0.0.1",
    show_default=True,
    help="Address to bind (another than the loopback one serves your network).",
)
@click.option("--port", type=click.IntRange(0, 65535), default=8765, show_default=True)
@click.option("--token", help="Token every request must carry (default: made up, printed).")
@click.option(
    "--no-token",
    is_flag=True,
    help="Serve without a token (loopback only). Unsafe: any program on this "
    "machine can then use the studio.",
)
@click.option(
    "--allow-host",
    "allow_hosts",
    multiple=True,
    metavar="NAME",
    help="Also serve requests for this host name (repeatable; loopback names and "
    "IP addresses always are).",
)
@click.option(
    "--work",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("dmt-studio"),
    show_default=True,
    help="Folder for uploads, masks and runs.",
)
@click.option(
    "--max-upload-mb",
    type=click.FloatRange(min=0, min_open=True),
    default=MAX_UPLOAD_MIB,
    show_default=True,
    help="Largest upload, MiB.",
)
@click.option(
    "--segmenter",
    nargs=2,
    metavar="ENCODER DECODER",
    default=None,
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="A promptable segmenter's ONNX files (SAM 2, docs/pipeline.md) to pick "
    "and follow the object with.",
)
def studio(
    folders: tuple[Path, ...],
    host: str,
    port: int,
    token: str | None,
    no_token: bool,
    allow_hosts: tuple[str, ...],
    work: Path,
    max_upload_mb: float,
    segmenter: tuple[Path, Path] | None,
) -> None:
    """Serve the studio for the clips under FOLDER... (only files there are read): open a
    clip, pick the object with a box and clicks, correct its masks, run and watch the sketch
    form, export it. Binds 127.0.0.1 unless --host says otherwise."""
    require_server()
    import uvicorn

    from dmt_plugins.commands.studio.app import create_app
    from dmt_plugins.commands.studio.workspace import Workspace

    if no_token and (token or not loopback(host)):
        raise click.UsageError("--no-token serves the loopback address only, without --token")
    if not no_token and not token:
        token = secrets.token_urlsafe(16)
    workspace = Workspace(list(folders), work, max_upload_mb, segmenter or None)
    app = create_app(workspace, token=token, hosts=(host, *allow_hosts))
    query = f"/?token={token}" if token else "/"
    click.echo(
        f"dmt studio: http://{host}:{port}{query}  (clips under "
        f"{', '.join(map(str, workspace.roots))}; Ctrl-C stops)"
    )
    # Open requests get SHUTDOWN_GRACE s, then the running run checkpoints (Runs.close).
    uvicorn.run(
        app, host=host, port=port, log_level="warning", timeout_graceful_shutdown=SHUTDOWN_GRACE
    )
