"""Checks of the sweep's command line that need nothing heavy (no dask, no Drake): they run before the
sweep file is read and before any cluster starts, so a bad ``--workers`` or ``--scheduler`` is refused at
once, and a scheduler port where nothing listens fails in one connect instead of the client's timeout."""

from __future__ import annotations

import os
import re
import socket
import time

from rrc_drake.sweep.spec import SweepError, SweepFailedError

__all__ = ["WORKERS_PER_CPU", "check_scheduler", "check_workers", "cpu_count", "probe_scheduler"]

#: ``--workers`` is at most this many times the CPUs this process may use.
WORKERS_PER_CPU = 4


def cpu_count() -> int:
    """The CPUs this process may run on (its affinity; os.cpu_count() where that is unknown)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")
_ADDRESS = re.compile(
    r"(?:(?P<scheme>[^:/]*)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):(?P<port>[0-9]{1,5})/?"
)


def check_scheduler(text: str) -> tuple[str, str, int]:
    """(scheme, host, port) of a ``--scheduler`` address, ``[scheme://]host:port``, checked as text.

    Raises:
        SweepError: empty, not of that form, an unknown scheme or a port outside 1-65535.
    """
    expected = f"expected SCHEME://HOST:PORT, e.g. tcp://node7:8786 (schemes {', '.join(_SCHEMES)})"
    if not text.strip():
        raise SweepError(f"--scheduler {text!r}: empty; {expected}, or leave it out for a local cluster")
    found = _ADDRESS.fullmatch(text.strip())
    if found is None:
        raise SweepError(f"--scheduler {text!r}: not a scheduler address; {expected}")
    scheme, host, port = found["scheme"] or "tcp", found["host"].strip("[]"), int(found["port"])
    if scheme not in _SCHEMES:
        raise SweepError(f"--scheduler {text!r}: unknown scheme {scheme!r}; {expected}")
    if not 1 <= port <= 65535:
        raise SweepError(f"--scheduler {text!r}: port {port} is not in 1-65535")
    return scheme, host, port


def check_workers(workers: int | None) -> int:
    """The local cluster's worker count: ``workers`` (default the CPU count), 1 to WORKERS_PER_CPU × CPUs."""
    most = WORKERS_PER_CPU * cpu_count()
    if workers is None:
        return cpu_count()
    if not 1 <= workers <= most:
        raise SweepError(
            f"--workers {workers}: must be 1 to {most} ({WORKERS_PER_CPU} × the {cpu_count()} CPUs this "
            "process may use); a run is one single-threaded process"
        )
    return workers


def probe_scheduler(text: str, timeout_s: float) -> None:
    """Fails fast (SweepFailedError, one line) where no scheduler answers at the address: a connection
    refused at once; for tcp://, also a peer that accepts but sends nothing within ``timeout_s`` (a dask
    scheduler sends its handshake as soon as it accepts; distributed's Client would wait for it forever)."""
    scheme, host, port = check_scheduler(text)
    if scheme == "ucx":
        return
    deadline = time.monotonic() + timeout_s
    within = f"within {timeout_s:g} s (scheduler_timeout_s)"
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as sock:
            if scheme != "tcp":  # TLS and websockets wait for the client to speak first
                return
            sock.settimeout(max(deadline - time.monotonic(), 0.1))
            if not sock.recv(1):
                raise SweepFailedError(
                    f"--scheduler {text!r}: the peer closed the connection without a handshake (not a dask "
                    "scheduler?)"
                )
    except ConnectionRefusedError:
        raise SweepFailedError(f"--scheduler {text!r}: connection refused (nothing listens there)") from None
    except socket.gaierror as e:
        raise SweepFailedError(f"--scheduler {text!r}: unknown host {host!r} ({e.strerror})") from None
    except TimeoutError:
        raise SweepFailedError(f"--scheduler {text!r}: no scheduler answered {within}") from None
    except OSError as e:
        raise SweepFailedError(f"--scheduler {text!r}: cannot connect: {e.strerror or e}") from None
