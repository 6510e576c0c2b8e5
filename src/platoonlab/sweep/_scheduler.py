"""The ``--scheduler`` address: parsed, and the peer checked to be a Dask scheduler, before a
client connects (a Dask client reading another server's bytes as message lengths may try to
allocate exabytes, or wait forever).
"""

from __future__ import annotations

import socket
import struct

from platoonlab.errors import PlatoonlabInputError, shorten

PROBE_TIMEOUT = 5.0
"""Seconds a server is given to connect and send the Dask handshake."""

MAX_HANDSHAKE_BYTES = 1 << 20
"""Largest first message a Dask scheduler is believed to send (its handshake is < 1 KiB)."""

_PROTOCOLS = ("tcp", "tls")


def _refuse(address: str, reason: str) -> PlatoonlabInputError:
    return PlatoonlabInputError(f"--scheduler {shorten(address)}: {reason}")


def parse_address(address: str) -> tuple[str, str, int]:
    """``(protocol, host, port)`` of a scheduler address ``[tcp://|tls://]host:port``.

    Raises
    ------
    PlatoonlabInputError
        For another protocol, a missing host or a port that is not in 1..65535.
    """
    protocol, sep, rest = address.partition("://")
    if not sep:
        protocol, rest = "tcp", address
    if protocol not in _PROTOCOLS:
        raise _refuse(address, f"unsupported protocol {shorten(protocol)!r} "
                               "(give tcp://HOST:PORT or tls://HOST:PORT)")
    host, colon, port_text = rest.rpartition(":")
    host = host.strip("[]")
    if not colon or not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise _refuse(address, "not a scheduler address (expected [tcp://]HOST:PORT, "
                               "e.g. tcp://127.0.0.1:8786)")
    return protocol, host, int(port_text)


def probe_scheduler(address: str, timeout: float | None = None) -> str:
    """Check that a Dask scheduler answers at ``address`` and return the address to connect to.

    A Dask scheduler speaks first: on a new connection it sends its handshake, one message
    framed by its length (8 bytes). The probe connects, reads at most that header and the
    message within ``timeout`` seconds and closes; it never sends anything. A server that
    says nothing (an HTTP server), or whose first bytes are not a plausible Dask message, is
    refused. (``tls://`` addresses are only parsed: the handshake is encrypted.) ``timeout``
    defaults to :data:`PROBE_TIMEOUT`.

    Raises
    ------
    PlatoonlabInputError
        One line naming the address: unparseable, nothing listening, no answer within
        ``timeout``, or not a Dask scheduler.
    """
    timeout = PROBE_TIMEOUT if timeout is None else timeout
    protocol, host, port = parse_address(address)
    if protocol == "tls":
        return address
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            sock.settimeout(timeout)
            header = _read(sock, 8)
            (size,) = struct.unpack("<Q", header)
            if not 8 <= size <= MAX_HANDSHAKE_BYTES:
                raise _refuse(address, "the server there is not a Dask scheduler (its first "
                                       "message is not a Dask handshake)")
            body = _read(sock, size)
            (frames,) = struct.unpack("<Q", body[:8])
            if not 0 < frames < 64:
                raise _refuse(address, "the server there is not a Dask scheduler")
    except TimeoutError:
        raise _refuse(address, f"no Dask scheduler answered within {timeout:g} s (the "
                               "server there sent no Dask handshake)") from None
    except (ConnectionError, EOFError):
        raise _refuse(address, "the server there closed the connection: not a Dask "
                               "scheduler") from None
    except OSError as exc:
        raise _refuse(address, f"cannot connect ({exc.strerror or exc})") from None
    return f"tcp://{host}:{port}"


def _read(sock: socket.socket, n: int) -> bytes:
    """Exactly ``n`` bytes (``EOFError`` if the peer closes first)."""
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise EOFError
        data += chunk
    return data


__all__ = ["PROBE_TIMEOUT", "parse_address", "probe_scheduler"]
