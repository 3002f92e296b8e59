"""One interface for both bridges: a Link moves encoded frames between the virtual side
(``role='virtual'``: sends commands, receives states) and the physical side
(``role='physical'``: receives commands, sends states).

Received payloads are handed to ``on_payload(payload: bytes, received_ns: int)`` from the
transport's own thread (MQTT) or from ``poll()`` (ADS); the receiver decodes and counts.
"""
from __future__ import annotations

import socket
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Callable
from urllib.parse import urlparse

from cbtools.errors import BadInput

OnPayload = Callable[[bytes, int], None]


class TransportError(BadInput):
    """The broker or PLC cannot be reached; names the address (exit 2)."""


@dataclass(frozen=True)
class Address:
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.host}:{self.port}"


def parse_broker_url(url: str) -> Address:
    """'mqtt://host:port' (port defaults to 1883) -> Address; BadInput naming the URL otherwise."""
    u = urlparse(url)
    if u.scheme not in ("mqtt", "tcp") or not u.hostname:
        raise BadInput(f"--broker '{url}' is not of the form mqtt://host:port")
    try:
        port = u.port or 1883
    except ValueError:
        raise BadInput(f"--broker '{url}' has an invalid port") from None
    return Address(u.hostname, port)


def check_reachable(addr: Address, what: str, timeout_s: float = 2.0) -> None:
    """Open and close a TCP connection; TransportError naming the address if that fails."""
    try:
        with socket.create_connection((addr.host, addr.port), timeout=timeout_s):
            pass
    except OSError as e:
        raise TransportError(f"cannot reach the {what} at {addr}: {e.strerror or e}") from None


def free_port(host: str = "127.0.0.1") -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def set_nodelay(sock) -> None:
    """Disable Nagle: without it a QoS 1 round trip on loopback costs ~20 ms instead of ~0.3 ms."""
    if sock is not None and sock.family in (socket.AF_INET, socket.AF_INET6):
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


class Link(ABC):
    """A connected bridge endpoint."""

    role: str
    reconnects: int = 0

    @abstractmethod
    def send(self, payload: bytes) -> bool:
        """Send one frame; False when it could not be handed to the medium (counted lost)."""

    def poll(self) -> None:
        """Polling transports read the peer's variable here; push transports do nothing."""

    @abstractmethod
    def close(self) -> None: ...

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def sleep_until(deadline_ns: int) -> None:
    """Sleep to a monotonic deadline (no spinning: the CPU is shared with the peer and broker)."""
    left = deadline_ns - time.monotonic_ns()
    if left > 0:
        time.sleep(left * 1e-9)
