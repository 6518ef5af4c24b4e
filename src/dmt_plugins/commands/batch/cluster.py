"""Where a batch's Ray comes from: an embedded instance (this machine's CPUs and GPUs, no
dashboard, shut down at the end) or a running cluster joined by ``--address``. A missing Ray, a
malformed address and a cluster that does not answer are each one line, before anything is
written, and an address that does not answer fails within :data:`REACH_TIMEOUT_S` (Ray itself
waits minutes for a head node that is not there)."""

from __future__ import annotations

import logging
import os
import signal
import socket
import threading
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from dmt_core.errors import DmtError, InputError

INSTALL = "dmt batch needs Ray: pip install 'dmt-sketch[batch]'"
CLIENT_SCHEME = "ray://"
#: Seconds a cluster's address has to accept a connection.
REACH_TIMEOUT_S = 10.0
#: Connections tried through Ray's client before giving up (see :func:`_connect`).
CLIENT_ATTEMPTS = 3
_WHAT_TO_DO = (
    "check the address, that `ray start --head` runs there and that this machine reaches its "
    "port, or leave --address out to run on this machine"
)


def require_ray() -> Any:
    """The ``ray`` module, or a one-line :class:`DmtError` naming the extra to install."""
    try:
        import ray
    except ImportError:
        raise DmtError(INSTALL) from None
    return ray


@contextmanager
def ray_session(address: str | None) -> Iterator[Any]:
    """Ray, connected to the cluster at ``address`` (``auto``, ``HOST:PORT``,
    ``ray://HOST:PORT``) or embedded when None; shut down after the block when this call
    started it (a caller's own ``ray.init`` is left alone).

    Raises:
        DmtError: Ray is not installed.
        InputError: the address is malformed, does not answer, or Ray refuses it.
    """
    ray = require_ray()
    if ray.is_initialized():
        yield ray
        return
    on_sigterm = signal.getsignal(signal.SIGTERM)
    _connect(ray, address)
    _restore_sigterm(on_sigterm)
    try:
        yield ray
    finally:
        ray.shutdown()


#: Ray starts its workers at nice 15, under its own daemons. Embedded, the workers run the
#: clips the user asked for, as `dmt run` would at nice 0: at 15 any busy program on the
#: machine starves them (seen: a clip's worker at 4% of a core beside two busy jobs).
EMBEDDED_SYSTEM_CONFIG = {"worker_niceness": 0}


def _connect(ray: Any, address: str | None) -> None:
    quiet = {"log_to_driver": False, "logging_level": logging.WARNING}
    if not address:
        # "local": always a new embedded instance. Without it Ray joins the cluster its
        # /tmp/ray/ray_current_cluster file names, even a dead one a killed run left behind,
        # and then refuses num_cpus (seen: a fresh-clone CI beside a killed one).
        ray.init(
            address="local",
            num_cpus=os.cpu_count(),
            include_dashboard=False,
            _system_config=EMBEDDED_SYSTEM_CONFIG,
            **quiet,
        )
        return
    if address != "auto":
        _check_reachable(address)
    # Ray's client server sometimes loses the server process it forks for a new client
    # (ray-project/ray#63202, a few percent of connections), or starts it too slowly for the
    # client's connection timeout on a busy head: a new connection gets a new one.
    attempts = CLIENT_ATTEMPTS if address.startswith(CLIENT_SCHEME) else 1
    for attempt in range(1, attempts + 1):
        try:
            with warnings.catch_warnings():  # Ray's client warns before it raises: one line only
                warnings.simplefilter("ignore")
                ray.init(address=address, **quiet)
            return
        except (ConnectionError, ValueError, RuntimeError) as error:
            # A failed connection leaves Ray half set up; the next ray.init in this process
            # (a retry, or the user's next batch) would fail on that, not on its own address.
            ray.shutdown()
            if isinstance(error, (ConnectionError, RuntimeError)) and attempt < attempts:
                continue
            raise InputError(
                f"cannot join the Ray cluster at {address!r}: {first_line(error).rstrip('.:')}; "
                f"{_WHAT_TO_DO}"
            ) from None


def _restore_sigterm(handler: Any) -> None:
    """Put the SIGTERM handler from before ``ray.init`` (dmt's: stop like Ctrl-C, so the batch
    says what finished) back over Ray's, which exit at once (and, from its C++ core, print a
    stack dump)."""
    if threading.current_thread() is threading.main_thread() and handler is not None:
        signal.signal(signal.SIGTERM, handler)


def _check_reachable(address: str) -> None:
    host, port = _host_and_port(address)
    try:
        socket.create_connection((host, port), timeout=REACH_TIMEOUT_S).close()
    except OSError as error:
        reason = error.strerror or type(error).__name__
        raise InputError(
            f"no Ray cluster answers at {address!r} ({reason}); {_WHAT_TO_DO}"
        ) from None


def first_line(error: BaseException) -> str:
    """An exception's message as one line (Ray's run to many), or its type's name."""
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def _host_and_port(address: str) -> tuple[str, int]:
    """``(host, port)`` of ``HOST:PORT`` or ``ray://HOST:PORT``."""
    host, _, port = address.removeprefix(CLIENT_SCHEME).rpartition(":")
    if not host or not port.isdigit():
        raise InputError(
            f"--address {address!r} is not auto, HOST:PORT or {CLIENT_SCHEME}HOST:PORT "
            "(e.g. 10.0.0.5:6379, or ray://10.0.0.5:10001 through Ray's client)"
        )
    return host.strip("[]"), int(port)
