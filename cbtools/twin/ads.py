"""TwinCAT ADS link (pyads) and the stand-in PLC (pyads' own AdsTestServer).

The PLC holds two variables of type ``ST_TwinFrame`` (84 bytes, the lossless codec layout):
``GVL_Twin.stCommand`` written by the bridge and ``GVL_Twin.stState`` written by the PLC.
The bridge looks both symbol handles up once and then reads/writes by handle, polling the
state variable (no ADS notifications): a name lookup per call cannot hold 1 kHz.

The AMS router port is fixed at 48898 by the ADS protocol, so a stand-in PLC takes the first
loopback address (127.0.0.x) where that port is free.
"""
from __future__ import annotations

import collections
import contextlib
import ctypes
import os
import sys
import threading
import time
from collections.abc import Callable

from cbtools.twin.codec import LosslessCodec
from cbtools.twin.constants import ADS_COMMAND_VAR, ADS_PORT, ADS_STATE_VAR
from cbtools.twin.transport import Address, Link, OnPayload, TransportError, check_reachable

AMS_TCP_PORT = 48898
FRAME_BYTES = LosslessCodec.LENGTH
_FrameType = ctypes.c_ubyte * FRAME_BYTES


def default_net_id(ip: str) -> str:
    return f"{ip}.1.1"


class AdsLink(Link):
    """The bridge's side: writes commands, polls states, by cached symbol handles."""

    def __init__(self, ip: str, *, net_id: str | None = None, ams_port: int = ADS_PORT,
                 command_var: str = ADS_COMMAND_VAR, state_var: str = ADS_STATE_VAR,
                 on_payload: OnPayload, timeout_ms: int = 1000) -> None:
        import pyads

        self.role = "virtual"
        self._pyads = pyads
        self.net_id = net_id or default_net_id(ip)
        where = f"ADS {self.net_id}:{ams_port} at {ip}:{AMS_TCP_PORT}"
        self.where = where
        check_reachable(Address(ip, AMS_TCP_PORT), f"PLC (AMS net id {self.net_id}, port {ams_port})")
        self._on_payload = on_payload
        self._last = b""
        self._lock = threading.Lock()
        self.conn = pyads.Connection(self.net_id, ams_port, ip)
        try:
            self.conn.open()
            self.conn.set_timeout(timeout_ms)
            self.conn.read_state()
            self._h_cmd = self.conn.get_handle(command_var)
            self._h_state = self.conn.get_handle(state_var)
        except pyads.ADSError as e:
            self.conn.close()
            raise TransportError(f"the PLC ({where}) refused the connection or the variables "
                                 f"{command_var}, {state_var}: {e}") from None
        self._group = pyads.constants.ADSIGRP_SYM_VALBYHND

    def send(self, payload: bytes) -> bool:
        try:
            with self._lock:
                self.conn.write(self._group, self._h_cmd, payload, _FrameType)
            return True
        except self._pyads.ADSError:
            return False

    def read_state(self) -> bytes | None:
        try:
            with self._lock:
                data = self.conn.read(self._group, self._h_state, _FrameType, return_ctypes=True)
        except self._pyads.ADSError:
            return None
        return bytes(data)

    def poll(self) -> None:
        data = self.read_state()
        t = time.monotonic_ns()
        if data is not None and data != self._last:
            self._last = data
            self._on_payload(data, t)

    def close(self) -> None:
        try:
            for h in (getattr(self, "_h_cmd", None), getattr(self, "_h_state", None)):
                if h is not None:
                    self.conn.release_handle(h)
        except self._pyads.ADSError:
            pass
        with _quiet_stderr():                        # adslib logs every closed socket on fd 2
            self.conn.close()
            time.sleep(0.01)


@contextlib.contextmanager
def _quiet_stderr():
    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


class StandInPlc:
    """The PLC's ADS face on loopback: AdsTestServer + AdvancedHandler + named PLCVariables.

    on_command(payload, received_ns) is called in the server thread the moment the bridge's
    write lands in PLC memory (the PLC task reads it from there on its next cycle).
    """

    def __init__(self, on_command: Callable[[bytes, int], None], ip: str | None = None,
                 command_var: str = ADS_COMMAND_VAR, state_var: str = ADS_STATE_VAR) -> None:
        from pyads import constants
        from pyads.testserver import AdvancedHandler, PLCVariable

        class _Inbox(PLCVariable):
            def write(self, value: bytes, request=None) -> None:
                super().write(value, request)
                on_command(bytes(value), time.monotonic_ns())

        self.handler = AdvancedHandler()
        self.command = _Inbox(command_var, bytes(FRAME_BYTES), ads_type=constants.ADST_VOID,
                              symbol_type="ST_TwinFrame")
        self.state = PLCVariable(state_var, bytes(FRAME_BYTES), ads_type=constants.ADST_VOID,
                                 symbol_type="ST_TwinFrame")
        self.handler.add_variable(self.command)
        self.handler.add_variable(self.state)
        self.server, self.ip = self._bind(ip)
        # the test server keeps every request it saw; bound it so a long run does not grow
        self.server.request_history = collections.deque(maxlen=10_000)
        self.server.server.listen(5)                 # listen before the thread does: no refused race
        self.server.start()

    def _bind(self, ip: str | None):
        from pyads.testserver import AdsTestServer

        candidates = [ip] if ip else [f"127.0.0.{i}" for i in range(1, 250)]
        for cand in candidates:
            try:
                return AdsTestServer(handler=self.handler, ip_address=cand, port=AMS_TCP_PORT, logging=False), cand
            except OSError:
                continue
        raise TransportError(f"no loopback address has the ADS port {AMS_TCP_PORT} free for the stand-in PLC")

    def write_state(self, payload: bytes) -> None:
        """The PLC writes its own memory (no ADS round trip)."""
        self.state.value = payload

    def close(self) -> None:
        self.server.close()
        self.server.join(2)
