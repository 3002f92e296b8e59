"""MQTT link (paho-mqtt 2.x, CallbackAPIVersion.VERSION2).

TCP_NODELAY is set on the client socket as soon as it opens; on every (re)connect the link
subscribes again, so a broker restart costs only the frames sent while it was down (QoS 0
drops them; they are counted lost by the analysis).
"""
from __future__ import annotations

import threading
import time

import paho.mqtt.client as mqtt

from cbtools.twin.transport import Address, Link, OnPayload, TransportError, set_nodelay


class MqttLink(Link):
    def __init__(self, addr: Address, *, role: str, send_topic: str, recv_topic: str,
                 on_payload: OnPayload, qos: int = 0, client_id: str | None = None,
                 connect_timeout_s: float = 5.0) -> None:
        if qos not in (0, 1):
            raise ValueError(f"qos must be 0 or 1, got {qos}")
        self.addr, self.role, self.qos = addr, role, qos
        self.send_topic, self.recv_topic = send_topic, recv_topic
        self._on_payload = on_payload
        self._connected = threading.Event()
        self._subscribed = threading.Event()
        self.reconnects = 0
        self.disconnects = 0
        self._connects = 0
        c = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=client_id or f"cbtools-{role}-{id(self):x}",
                        protocol=mqtt.MQTTv311, clean_session=True)
        c.on_socket_open = lambda client, userdata, sock: set_nodelay(sock)
        c.on_connect = self._on_connect
        c.on_disconnect = self._on_disconnect
        c.on_subscribe = lambda *a: self._subscribed.set()
        c.on_message = self._on_message
        c.reconnect_delay_set(min_delay=1, max_delay=2)
        c.max_queued_messages_set(0)
        self.client = c
        try:
            c.connect(addr.host, addr.port, keepalive=10)
        except OSError as e:
            raise TransportError(f"cannot reach the MQTT broker at mqtt://{addr}: {e.strerror or e}") from None
        c.loop_start()
        if not (self._connected.wait(connect_timeout_s) and self._subscribed.wait(connect_timeout_s)):
            self.close()
            raise TransportError(f"the MQTT broker at mqtt://{addr} did not accept the connection "
                                 f"within {connect_timeout_s:g} s")

    def _on_connect(self, client, userdata, flags, reason_code, properties) -> None:
        if reason_code.is_failure:
            return
        self._connects += 1
        if self._connects > 1:
            self.reconnects += 1
        client.subscribe(self.recv_topic, qos=self.qos)      # resubscribe on every reconnect
        self._connected.set()

    def _on_disconnect(self, client, userdata, flags, reason_code, properties) -> None:
        self._connected.clear()
        self.disconnects += 1

    def _on_message(self, client, userdata, msg) -> None:
        self._on_payload(msg.payload, time.monotonic_ns())

    @property
    def connected(self) -> bool:
        return self._connected.is_set()

    def send(self, payload: bytes) -> bool:
        if not self._connected.is_set():
            return False
        info = self.client.publish(self.send_topic, payload, qos=self.qos)
        self._last_info = info
        return info.rc == mqtt.MQTT_ERR_SUCCESS

    def close(self) -> None:
        last = getattr(self, "_last_info", None)
        if last is not None and self._connected.is_set():
            try:                                     # the last frame leaves before DISCONNECT
                last.wait_for_publish(0.5)
            except (RuntimeError, ValueError):
                pass
        try:
            self.client.disconnect()
        finally:
            self.client.loop_stop()
