"""One interface for both bridges: a Link moves encoded frames between the virtual side
(``role='virtual'``: sends commands, receives states) and the physical side
(``role='physical'``: receives commands, sends states).

Received payloads are handed to ``on_payload(payload: bytes, received_ns: int)`` from the
transport's own thread (MQTT) or from ``poll()`` (ADS); the receiver decodes and counts.
"""
from __future__ import annotations

import re
import socket
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from urllib.parse import unquote, urlsplit

from cbtools.errors import BadInput

OnPayload = Callable[[bytes, int], None]

#: Flow control (the embedded broker): a peer's ack that has not moved for this long is not
#: coming (an injected fault, a refused frame, a peer gone); the sender stops waiting for it.
ACK_STALL_S = 2.0


class TransportError(BadInput):
    """The broker or PLC cannot be reached; names the address (exit 2)."""


@dataclass(frozen=True)
class Address:
    host: str
    port: int

    def __str__(self) -> str:
        return f"[{self.host}]:{self.port}" if ":" in self.host else f"{self.host}:{self.port}"


MQTT_SCHEMES = {"mqtt": 1883, "tcp": 1883, "mqtts": 8883, "ssl": 8883}
"""URL scheme -> default port; mqtts / ssl are MQTT over TLS."""
REDACTED = "***"
"""What a password in a URL becomes wherever the URL is stored or printed."""


@dataclass(frozen=True)
class BrokerUrl:
    """A parsed broker URL. ``str()`` and ``repr()`` never show the password."""

    scheme: str
    host: str
    port: int
    username: str = ""
    password: str = field(default="", repr=False)

    @property
    def tls(self) -> bool:
        return self.scheme in ("mqtts", "ssl")

    @property
    def addr(self) -> Address:
        return Address(self.host, self.port)

    def __str__(self) -> str:
        """scheme://host:port, without the credentials."""
        return f"{'mqtts' if self.tls else 'mqtt'}://{self.addr}"


def redact_url(url: str) -> str:
    """The URL with any password in its user-info replaced by '***' (safe to print or store).

    Works on malformed URLs too (it does not parse them): everything between the scheme (or
    the start) and the last '@' is user-info; what follows its first ':' is the password.
    """
    m = re.match(r"^([A-Za-z][A-Za-z0-9+.-]*://)?(.*)@([^@]*)$", url, re.S)
    if m is None:
        return url
    user, colon, _ = m.group(2).partition(":")
    return f"{m.group(1) or ''}{user}{':' + REDACTED if colon else ''}@{m.group(3)}"


def parse_broker_url(url: str, what: str = "broker") -> BrokerUrl:
    """'mqtt://[user[:password]@]host[:port]' (port 1883) or 'mqtts://...' (TLS, port 8883)
    -> BrokerUrl; ValueError naming ``what`` and the URL (password redacted) otherwise.

    User and password are percent-decoded ('%40' is '@', '%3A' is ':')."""
    shown = redact_url(url)
    form = "mqtt://[user@]host[:port] or mqtts://[user@]host[:port]"
    try:
        u = urlsplit(url.strip())
        host = u.hostname
        port = u.port
    except ValueError as e:                          # "Invalid IPv6 URL", "Port out of range 0-65535"
        raise ValueError(f"{what} '{shown}' is not a valid URL ({e}); expected {form}") from None
    if u.scheme.lower() not in MQTT_SCHEMES:
        raise ValueError(f"{what} '{shown}' has scheme '{u.scheme}'; expected {form}")
    if not host:
        raise ValueError(f"{what} '{shown}' names no host; expected {form}")
    if u.path not in ("", "/") or u.query or u.fragment:
        raise ValueError(f"{what} '{shown}' has a path, query or fragment; expected {form}")
    if port == 0:
        raise ValueError(f"{what} '{shown}' has port 0; expected a port in 1..65535")
    scheme = u.scheme.lower()
    return BrokerUrl(scheme, host, port or MQTT_SCHEMES[scheme], unquote(u.username or ""),
                     unquote(u.password or ""))


def check_reachable(addr: Address, what: str, timeout_s: float = 2.0, where: str | None = None) -> None:
    """Open and close a TCP connection; TransportError naming the address (or ``where``) if that fails."""
    try:
        with socket.create_connection((addr.host, addr.port), timeout=timeout_s):
            pass
    except OSError as e:
        reason = e.strerror or str(e) or type(e).__name__
        raise TransportError(f"cannot reach the {what} at {where or addr}: {reason}") from None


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

    def poll(self) -> None:  # noqa: B027 - a hook on purpose: push transports keep this no-op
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
