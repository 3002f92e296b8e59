"""The physical robot module as its own process: what a PLC is to the bridge.

    python -m cbtools.twin.peer --transport mqtt --broker 127.0.0.1:1883 --robot kr120 ...

It receives commands (MQTT subscription, or writes into its ADS variable), refuses
malformed and out-of-limit frames (counted, logged, never applied), runs the PLC cycle
(relative mode, PT1 filter, RSI quantization; ``--mode virtual`` skips filter and
quantization: a second virtual robot for the VtoV measurements), and sends its measured
joints back with the highest command sequence it holds as ``ack``. It prints ``ready <ip>``
once listening and stops when its stdin closes, writing what it received to ``--record``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time

import numpy as np

from cbtools.errors import BadInput, CbtoolsError
from cbtools.twin.codec import Frame, FrameError, LosslessCodec, get_codec
from cbtools.twin.config import MqttEndpoint
from cbtools.twin.constants import ENV_PASSWORD, ENV_USERNAME, FRAME_JOINTS, JOINT_RESOLUTIONS, MAX_MEASURED
from cbtools.twin.kinematics import chain
from cbtools.twin.physical import PhysicalConfig, PhysicalRobotCore, limits_violation
from cbtools.twin.transport import ACK_STALL_S, parse_broker_url, sleep_until

MAX_FAULT_TEXTS = 50


class Peer:
    def __init__(self, a: argparse.Namespace) -> None:
        self.a = a
        self.codec = get_codec(a.codec, a.joint_resolution) if a.transport == "mqtt" else LosslessCodec()
        ch = chain(a.robot)
        self.lower, self.upper = ch.lower.copy(), ch.upper.copy()
        unused = [i for i in range(7) if i not in ch.slots]
        self.lower[unused], self.upper[unused] = -1e-9, 1e-9
        origin = np.array([float(v) for v in a.origin.split(",")]) if a.origin else ch.home
        virtual = a.mode == "virtual"
        cfg = PhysicalConfig(cycle_s=a.cycle_s, filter_tau_s=0.0 if virtual else a.tau_s, quantize=not virtual)
        self.core = PhysicalRobotCore(cfg, origin, self.lower, self.upper)
        self.lock = threading.Lock()
        self.pending: np.ndarray | None = None
        self.ack = -1
        self.state_seq = 0
        self.rx_seq: list[int] = []
        self.rx_sent: list[int] = []
        self.rx_recv: list[int] = []
        self.malformed = 0
        self.refused = 0
        self.faults: list[str] = []
        self.state_sent = 0
        self.seen_state = -1                          # last state seq the bridge says it received
        self.seen_at = time.monotonic_ns()
        self.window_off_at: int | None = None
        self.state_skipped = 0
        self.link = None
        self.plc = None
        self.first_command_ns: int | None = None
        self.fault_dropped = 0
        self.record_measured = not virtual and bool(a.record)
        self.meas_t = np.zeros(0, np.int64)           # the robot's own record, one row per PLC cycle
        self.meas_q = np.zeros((0, 7))
        self.n_meas = 0

    def _fault_active(self, now_ns: int) -> bool:
        """--fault drop: inside the window after the first command, every command frame is lost."""
        if self.a.fault != "drop" or self.first_command_ns is None:
            return False
        t = (now_ns - self.first_command_ns) * 1e-9
        return self.a.fault_start_s <= t < self.a.fault_start_s + self.a.fault_duration_s

    # -- receive (transport thread) ------------------------------------------------------
    def on_command(self, payload: bytes, received_ns: int) -> None:
        try:
            f = self.codec.decode(payload)
        except FrameError as e:
            with self.lock:
                self.malformed += 1
                self._fault(f"malformed command frame: {e}")
            return
        q = np.asarray(f.joints)
        bad = limits_violation(q, self.lower, self.upper, FRAME_JOINTS)
        with self.lock:
            if self.first_command_ns is None:
                self.first_command_ns = received_ns
            if self._fault_active(received_ns):     # injected fault: the frame never arrives
                self.fault_dropped += 1
                return
            self.rx_seq.append(f.seq)
            self.rx_sent.append(f.sent_ns)
            self.rx_recv.append(received_ns)
            if bad is not None:
                self.refused += 1
                self._fault(f"command {f.seq} refused: {bad}")
                return
            self.pending = q
            self.ack = max(self.ack, f.seq)
            if f.ack > self.seen_state:
                self.seen_state, self.seen_at = f.ack, received_ns
            if self.plc is not None:            # ADS: the state variable acknowledges at once
                self._publish(received_ns)

    def _fault(self, text: str) -> None:
        if len(self.faults) < MAX_FAULT_TEXTS:
            self.faults.append(text)
        print(f"peer: {text}", file=sys.stderr, flush=True)

    # -- send ----------------------------------------------------------------------------
    def _window_full(self, now_ns: int) -> bool:
        """--state-window: the bridge has not received the last N states (the broker fell behind);
        the sample is skipped (not sent, not counted) until it has, unless its word has not moved
        for ACK_STALL_S (commands lost: an injected fault), then not again until it moves."""
        if not self.a.state_window or self.state_seq - 1 - self.seen_state < self.a.state_window:
            return False
        if self.window_off_at == self.seen_state:
            return False
        if now_ns - self.seen_at > ACK_STALL_S * 1e9:
            self.window_off_at = self.seen_state
            return False
        return True

    def _publish(self, now_ns: int) -> None:
        if self.plc is None and self._window_full(now_ns):
            self.state_skipped += 1
            return
        frame = Frame(self.state_seq, now_ns, self.ack, tuple(self.core.measured.tolist()))
        payload = self.codec.encode(frame)
        self.state_seq += 1
        self.state_sent += 1
        if self.plc is not None:
            self.plc.write_state(payload)
        else:
            self.link.send(payload)

    # -- PLC cycle -----------------------------------------------------------------------
    def run(self) -> None:
        a = self.a
        if a.transport == "mqtt":
            from cbtools.twin.mqtt import MqttLink

            try:
                url = parse_broker_url(a.broker, what="--broker")
            except ValueError as e:
                raise BadInput(str(e)) from None
            ep = MqttEndpoint(url,
                              os.environ.get(ENV_USERNAME, ""), os.environ.get(ENV_PASSWORD, ""),
                              a.ca_file, a.cert_file, a.key_file)
            self.link = MqttLink(ep.url.addr, role="physical", send_topic=a.state_topic,
                                 recv_topic=a.command_topic, on_payload=self.on_command, qos=a.qos,
                                 username=ep.username, password=ep.password, ssl_context=ep.ssl_context())
            where = str(ep.url)
        else:
            from cbtools.twin.ads import StandInPlc

            self.plc = StandInPlc(self.on_command, ip=a.ads_ip or None)
            where = self.plc.ip
        with self.lock:
            self.core.cycle()
            if self.plc is not None:               # the state variable holds a pose from the start;
                self._publish(time.monotonic_ns())  # over MQTT nobody listens yet (it would count lost)
        stop = threading.Event()
        threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
        print(f"ready {where}", flush=True)
        period_ns = int(a.cycle_s * 1e9)
        every = max(1, round(1.0 / (a.state_rate * a.cycle_s)))
        k = 0
        deadline = time.monotonic_ns()
        while not stop.is_set():
            deadline += period_ns
            sleep_until(deadline)
            now = time.monotonic_ns()
            if now - deadline > 50 * period_ns:     # fell far behind (paused): do not burst
                deadline = now
            with self.lock:
                if self.pending is not None:
                    self.core.command(self.pending)
                    self.pending = None
                self.core.cycle()
                if self.record_measured and self.n_meas < MAX_MEASURED:
                    self._record(now)
                k += 1
                if k % every == 0:
                    self._publish(now)
        self.close()

    def _record(self, now_ns: int) -> None:
        if self.n_meas == len(self.meas_t):             # grow by doubling (no object per sample)
            n = max(4096, 2 * self.n_meas)
            self.meas_t = np.resize(self.meas_t, n)
            self.meas_q = np.resize(self.meas_q, (n, 7))
        self.meas_t[self.n_meas] = now_ns
        self.meas_q[self.n_meas] = self.core.measured
        self.n_meas += 1

    def close(self) -> None:
        if self.fault_dropped:
            self._fault(f"injected fault {self.a.fault}: {self.fault_dropped} command frame(s) lost "
                        f"from {self.a.fault_start_s:g} s for {self.a.fault_duration_s:g} s after the first command")
        if self.link is not None:
            self.link.close()
        if self.plc is not None:
            self.plc.close()
        if self.a.record:
            extra = {}
            if self.record_measured:
                extra = {"meas_t": self.meas_t[:self.n_meas], "meas_q": self.meas_q[:self.n_meas]}
            np.savez(self.a.record, seq=np.array(self.rx_seq, np.int64), sent_ns=np.array(self.rx_sent, np.int64),
                     recv_ns=np.array(self.rx_recv, np.int64), **extra,
                     meta=json.dumps({"malformed": self.malformed, "refused": self.refused,
                                      "state_sent": self.state_sent, "faults": self.faults,
                                      "fault_dropped": self.fault_dropped,
                                      "state_skipped": self.state_skipped,
                                      "reconnects": getattr(self.link, "reconnects", 0)}))


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--transport", choices=("mqtt", "ads"), required=True)
    p.add_argument("--broker", default="", help="mqtt://host:port or mqtts://host:port of the MQTT broker "
                   "(user name and password: $CBTOOLS_MQTT_USERNAME, $CBTOOLS_MQTT_PASSWORD)")
    p.add_argument("--ca-file", default="", help="mqtts: PEM CA certificate(s)")
    p.add_argument("--cert-file", default="", help="mqtts: PEM client certificate")
    p.add_argument("--key-file", default="", help="mqtts: PEM key of --cert-file")
    p.add_argument("--command-topic", default="cbtools/kr120/command")
    p.add_argument("--state-topic", default="cbtools/kr120/state")
    p.add_argument("--qos", type=int, default=0)
    p.add_argument("--codec", default="fixed")
    p.add_argument("--joint-resolution", default="0.001rad", choices=JOINT_RESOLUTIONS)
    p.add_argument("--fault", choices=("none", "drop"), default="none")
    p.add_argument("--fault-start-s", type=float, default=3.0)
    p.add_argument("--fault-duration-s", type=float, default=1.5)
    p.add_argument("--ads-ip", default="", help="loopback address for the stand-in PLC (default: first free)")
    p.add_argument("--robot", default="kr120")
    p.add_argument("--mode", choices=("physical", "virtual"), default="physical")
    p.add_argument("--origin", default="", help="comma-separated A1..A6,E1 at activation (rad, m)")
    p.add_argument("--cycle-s", type=float, default=0.001)
    p.add_argument("--tau-s", type=float, default=0.02)
    p.add_argument("--state-rate", type=float, default=250.0)
    p.add_argument("--record", default="")
    p.add_argument("--state-window", type=int, default=0,
                   help="flow control: skip a state sample while this many sent states are not yet "
                        "reported received by the bridge (in its command frames' ack; 0: off)")
    return p.parse_args(argv)


def main(argv=None) -> None:
    sys.setswitchinterval(2e-4)   # the transport thread must not wait 5 ms for the PLC cycle's GIL
    try:
        Peer(parse_args(argv)).run()
    except CbtoolsError as e:                    # one line: the bridge shows it as the reason
        print(f"peer: {e}", file=sys.stderr, flush=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
