"""What keeps the web pages a user visits away from the studio (as Jupyter's server does).

A server on 127.0.0.1 is reachable from every page the user's browser opens. Three checks, in
this order, on every HTTP request; each refusal is a 403 with one line, before any handler runs:

1. **Host.** A page on a domain that re-binds to 127.0.0.1 (DNS rebinding) is, for the browser,
   the same origin as that name, and may read every answer. Only the loopback names, IP
   literals (a rebinding needs a name), the name the studio is bound to and ``--allow-host``
   names are served.
2. **Token.** Made up at start and printed in the URL (``/?token=...``); the page sends it as
   the ``X-Dmt-Token`` header and in its pictures' URLs, and the first load keeps it in a
   ``SameSite=Strict`` cookie, which browsers never send with another site's requests.
3. **Same origin for changes.** A request that may change something (any method but GET and
   HEAD) needs ``Content-Type: application/json`` (a video's type, or
   ``application/octet-stream``, for an upload): the types a cross-site page may send without
   asking first (``text/plain``, forms) are refused. Its ``Origin`` (else its ``Referer``),
   where one is sent, must be the studio's own.
"""

from __future__ import annotations

import hmac
import ipaddress
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

#: The cookie the page's first load keeps the token in.
COOKIE = "dmt_studio_token"
#: Methods that only read.
READING = frozenset({"GET", "HEAD"})
#: Host names that are this machine.
LOOPBACK_NAMES = frozenset({"localhost", "localhost.localdomain"})
#: The one path that takes a body other than JSON: a video file.
UPLOAD_PATH = "/api/clips/upload"


@dataclass(frozen=True)
class GuardSettings:
    """What the guard allows.

    Attributes:
        token: the token every request must carry; None serves without one (``--no-token``).
        hosts: Host names served besides the loopback names and IP literals (lower case).
    """

    token: str | None = None
    hosts: frozenset[str] = frozenset()


def host_name(host_header: str) -> str:
    """The name of a Host header, without its port: ``"[::1]:8765"`` -> ``"::1"``."""
    value = host_header.strip().lower()
    if value.startswith("["):
        return value[1 : value.find("]")] if "]" in value else value
    return value.rsplit(":", 1)[0] if value.count(":") == 1 else value


def allowed_host(name: str, settings: GuardSettings) -> bool:
    """Whether a request for host ``name`` is the studio's own (see the module)."""
    if name in LOOPBACK_NAMES or name in settings.hosts:
        return True
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def refusal(request: Any, settings: GuardSettings) -> str | None:
    """Why ``request`` (a Starlette request) is refused, in one line; None where it passes."""
    host = request.headers.get("host", "")
    if not allowed_host(host_name(host), settings):
        return (
            f"host {host_name(host)!r} is not this studio's: open it by the address it printed "
            f"(or start it with --allow-host {host_name(host) or 'NAME'})"
        )
    if settings.token is not None and not _carries(request, settings.token):
        return "this studio needs its token: open the address it printed (…/?token=…)"
    if request.method not in READING:
        return _cross_site(request, host)
    return None


def _carries(request: Any, token: str) -> bool:
    given = (
        request.headers.get("x-dmt-token")
        or request.query_params.get("token")
        or request.cookies.get(COOKIE)
        or ""
    )
    return hmac.compare_digest(given.encode(), token.encode())


def _cross_site(request: Any, host: str) -> str | None:
    kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
    upload = request.url.path == UPLOAD_PATH
    if not (kind == "application/json" or (upload and _video_type(kind))):
        wanted = "a video's type" if upload else "application/json"
        return f"a request that changes something must be sent as {wanted}, not {kind or 'none'}"
    origin = request.headers.get("origin") or request.headers.get("referer")
    if origin is None:
        return None
    if urlsplit(origin).netloc.lower() != host.strip().lower():
        return f"cross-site request refused: it comes from {origin!r}, not from this studio"
    return None


def _video_type(kind: str) -> bool:
    return kind.startswith("video/") or kind == "application/octet-stream"


class Guard:
    """ASGI middleware: :func:`refusal` on every HTTP request; a page loaded with the right
    ``?token=`` keeps it in the :data:`COOKIE`."""

    def __init__(self, app: Any, settings: GuardSettings) -> None:
        self.app, self.settings = app, settings

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        from starlette.requests import Request
        from starlette.responses import JSONResponse

        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        request = Request(scope)
        refused = refusal(request, self.settings)
        if refused is not None:
            await JSONResponse({"error": refused}, 403)(scope, receive, send)
            return
        token = self.settings.token
        if token is None or "token" not in request.query_params or request.url.path != "/":
            await self.app(scope, receive, send)
            return

        async def keep_token(message: dict) -> None:
            if message["type"] == "http.response.start":
                cookie = f"{COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict"
                message = {
                    **message,
                    "headers": [*message["headers"], (b"set-cookie", cookie.encode())],
                }
            await send(message)

        await self.app(scope, receive, keep_token)
