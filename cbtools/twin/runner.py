"""The virtual robot module + bridge of ``twin run``: plays a plan through Algorithm 5,
sends each command over the chosen transport to the physical module (a separate process,
or a real PLC / robot), receives its measured joints, and keeps everything on one clock."""
from __future__ import annotations

import collections
import os
import select
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from cbtools.errors import BadInput
from cbtools.twin import constants as C
from cbtools.twin.codec import Frame, FrameError, LosslessCodec, get_codec
from cbtools.twin.config import TwinRunConfig
from cbtools.twin.kinematics import chain
from cbtools.twin.pca import PcaConfig, Playback
from cbtools.twin.physical import limits_violation
from cbtools.twin.recording import TwinRecording
from cbtools.twin.transport import ACK_STALL_S, TransportError, sleep_until

#: Flow control over the embedded broker: at most this many seconds of commands (at the
#: command rate) unacknowledged by the peer before the bridge waits for it. Longer than any
#: injected fault of the pipelines (1-1.5 s), so a fault still loses its frames.
EMBEDDED_WINDOW_S = 2.0


class TwinRunner:
    def __init__(self, cfg: TwinRunConfig, plan: np.ndarray, segments=None, *,
                 max_in_flight: int | None = None) -> None:
        """max_in_flight: flow control (None: off) -- before each command the bridge waits while
        this many sent commands are not yet acknowledged by the peer's state frames, so a
        transport that falls behind (the embedded broker on a loaded machine) slows the loop
        instead of queueing frames without bound."""
        self.cfg = cfg
        self.max_in_flight = max_in_flight
        self.flow_wait_ns = 0                        # time the loop spent waiting (flow control)
        self._flow_off_at: int | None = None         # ack stalled at this value: not waiting on it again
        self.ch = chain(cfg.robot)
        self.plan = plan
        self.segments = list(segments) if segments else [(cfg.trajectory, 0, len(plan))]
        self.codec = get_codec(cfg.codec, cfg.joint_resolution) if cfg.transport == "mqtt" else LosslessCodec()
        slack = np.where(np.arange(C.N_SLOTS) == C.E1_INDEX, 1e-4, 1e-3)   # rad / m beyond the limits
        self._state_lo, self._state_hi = self.ch.lower - slack, self.ch.upper + slack
        self.lock = threading.Lock()
        self.phys_q: np.ndarray | None = None
        self.phys_t: int | None = None
        self.rx_t: list[int] = []
        self.rx_q: list[tuple] = []
        self.rx_seq: list[int] = []
        self.rx_sent: list[int] = []
        self.rt: list[tuple[int, int, int]] = []
        self.sent_at: collections.deque[tuple[int, int]] = collections.deque()   # (seq, sent_ns) not yet acked
        self.last_ack = -1
        self.malformed_state = 0
        self.refused_plan = 0
        self.faults: list[tuple[int, str]] = []
        self.peer_proc: subprocess.Popen | None = None
        self.link = None
        self._tmp = tempfile.TemporaryDirectory(prefix="cbtools-twin-")
        self.peer_record = Path(self._tmp.name) / "peer.npz"

    # -- state frames from the physical side --------------------------------------------------
    def on_state(self, payload: bytes, received_ns: int) -> None:
        try:
            f = self.codec.decode(payload)
        except FrameError as e:
            with self.lock:
                self.malformed_state += 1
                self.faults.append((received_ns, f"malformed state frame: {e}"))
            return
        bad = limits_violation(f.joints, self._state_lo, self._state_hi, C.FRAME_JOINTS)
        if bad is not None:                          # a sensor glitch is not the robot's pose
            with self.lock:
                self.malformed_state += 1
                self.faults.append((received_ns, f"out-of-range state frame {f.seq}: {bad}"))
            return
        with self.lock:
            self.phys_q = np.asarray(f.joints)
            self.phys_t = received_ns
            self.rx_t.append(received_ns)
            self.rx_q.append(f.joints)
            self.rx_seq.append(f.seq)
            self.rx_sent.append(f.sent_ns)
            if f.ack > self.last_ack:
                self.last_ack = f.ack
                while self.sent_at and self.sent_at[0][0] <= f.ack:   # older ones were overtaken
                    seq, sent = self.sent_at.popleft()
                    if seq == f.ack:
                        self.rt.append((seq, sent, received_ns))

    # -- set-up --------------------------------------------------------------------------------
    def _spawn_peer(self, extra: list[str], env: dict[str, str] | None = None) -> str:
        c = self.cfg
        origin = ",".join(repr(float(v)) for v in self.plan[0])
        args = [sys.executable, "-m", "cbtools.twin.peer", "--transport", c.transport, "--robot", c.robot,
                "--mode", c.peer, "--origin", origin, "--cycle-s", str(c.plc_cycle_s),
                "--tau-s", str(c.filter_tau_s), "--state-rate", str(c.effective_state_rate),
                "--record", str(self.peer_record), "--fault", c.fault,
                "--fault-start-s", repr(float(c.fault_start_s)), "--fault-duration-s", repr(float(c.fault_duration_s)),
                *extra]
        child_env = {k: v for k, v in os.environ.items() if k not in (C.ENV_USERNAME, C.ENV_PASSWORD)}
        # the child writes peer.err through its own copy of the descriptor; the parent's is closed at once
        with open(Path(self._tmp.name) / "peer.err", "w") as err:
            self.peer_proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=err,
                                              text=True, env={**child_env, **(env or {}), "PYTHONUNBUFFERED": "1"})
        ready, _, _ = select.select([self.peer_proc.stdout], [], [], 30.0)
        line = self.peer_proc.stdout.readline() if ready else ""
        if not line.startswith("ready"):
            self._stop_peer()
            tail = (Path(self._tmp.name) / "peer.err").read_text()[-400:].strip().splitlines()
            raise TransportError(f"the simulated physical robot did not start: {tail[-1] if tail else 'no output'}")
        return line.split(maxsplit=1)[1].strip() if " " in line else ""

    def connect(self, broker=None) -> None:
        """broker: the MqttEndpoint (or a bare Address of an open broker) for the mqtt transport."""
        c = self.cfg
        if c.transport == "mqtt":
            from cbtools.twin.config import MqttEndpoint
            from cbtools.twin.mqtt import MqttLink
            from cbtools.twin.transport import Address, BrokerUrl

            ep = broker if isinstance(broker, MqttEndpoint) else \
                MqttEndpoint(BrokerUrl("mqtt", broker.host, broker.port)) if isinstance(broker, Address) else None
            if ep is None:
                raise TypeError(f"connect() needs the broker for the mqtt transport, got {broker!r}")
            cmd_t, st_t = c.topics()
            # the bridge connects first: a refused login or a TLS failure is reported by this
            # process, in its own words, before a peer is started
            self.link = MqttLink(ep.url.addr, role="virtual", send_topic=cmd_t, recv_topic=st_t,
                                 on_payload=self.on_state, qos=c.qos, username=ep.username,
                                 password=ep.password, ssl_context=ep.ssl_context())
            if c.peer != "none":
                extra = ["--broker", str(ep.url), "--command-topic", cmd_t, "--state-topic", st_t,
                         "--qos", str(c.qos), "--codec", c.codec, "--joint-resolution", c.joint_resolution]
                if self.max_in_flight is not None:      # the same back-pressure on the state stream
                    window = max(1, int(EMBEDDED_WINDOW_S * c.effective_state_rate))
                    extra += ["--state-window", str(window)]
                for flag, path in (("--ca-file", ep.ca_file), ("--cert-file", ep.cert_file),
                                   ("--key-file", ep.key_file)):
                    if path:
                        extra += [flag, path]
                env = {}                             # credentials by environment, never on a command line
                if ep.username:
                    env[C.ENV_USERNAME] = ep.username
                if ep.password:
                    env[C.ENV_PASSWORD] = ep.password
                self._spawn_peer(extra, env)
        else:
            from cbtools.twin.ads import AdsLink

            ip = c.ads_ip
            if c.peer != "none":
                ip = self._spawn_peer(["--ads-ip", c.ads_ip] if c.ads_ip else [])
            self.link = AdsLink(ip, net_id=c.ads_net_id or None, ams_port=c.ads_port,
                                command_var=c.ads_command_var, state_var=c.ads_state_var,
                                on_payload=self.on_state)

    # -- the control loop ----------------------------------------------------------------------
    def run(self, on_tick=None) -> TwinRecording:
        switch = sys.getswitchinterval()
        sys.setswitchinterval(2e-4)                  # receive threads get the GIL promptly
        try:
            return self._run(on_tick)
        finally:
            sys.setswitchinterval(switch)

    def _run(self, on_tick) -> TwinRecording:
        c = self.cfg
        plan = self._refuse_out_of_limits(self.plan)
        inf = float("inf")
        pca = PcaConfig(c.pca_threshold, c.pca_threshold_m, c.silence_s) if c.pca else PcaConfig(inf, inf, inf)
        pb = Playback(plan, pca)
        period = int(1e9 / c.effective_rate)
        n_ticks = int(round(c.duration * c.effective_rate)) if c.duration > 0 and not c.repeat else None
        passes = c.repeat or 1
        # a pass may be held by the PCA, but not forever
        max_ticks = n_ticks or passes * (3 * len(plan) + int(10 * c.effective_rate))
        vt, vq, ct, cs, cq, ok, ci, cp = [], [], [], [], [], [], [], []
        pass_no = 0
        seq = 0
        t0 = deadline = time.monotonic_ns()
        # wait for the first state so the PCA starts from a measured pose
        while self.phys_q is None and time.monotonic_ns() - t0 < 5e9:
            self.link.poll()
            time.sleep(0.002)
        deadline = time.monotonic_ns()
        tick = 0
        while tick < max_ticks and (n_ticks is not None or not pb.done):
            sleep_until(deadline)
            now = time.monotonic_ns()
            with self.lock:
                pq, pt = self.phys_q, self.phys_t
            cmd = pb.tick(now, pq, pt)
            vt.append(now); vq.append(cmd.copy())    # the virtual robot executes theta_next
            index, this_pass = pb.index, pass_no
            if pb.done and (n_ticks is not None or pass_no + 1 < passes):   # play the plan again
                pb.index = 0
                pass_no += 1
            bad = limits_violation(cmd, self.ch.lower, self.ch.upper, C.FRAME_JOINTS)
            if bad is not None:                      # refused before it is sent
                self.faults.append((now, f"command refused before sending: {bad}"))
            else:
                self._flow_control()
                sent_ns = time.monotonic_ns()
                # with flow control the command carries the last state seq received (the peer's window)
                seen = (self.rx_seq[-1] if self.rx_seq else -1) if self.max_in_flight is not None else -1
                payload = self.codec.encode(Frame(seq, sent_ns, seen, tuple(cmd.tolist())))
                with self.lock:
                    self.sent_at.append((seq, sent_ns))
                accepted = self.link.send(payload)
                ct.append(sent_ns); cs.append(seq); cq.append(cmd); ok.append(accepted)
                ci.append(index); cp.append(this_pass)
                seq += 1
            self.link.poll()
            if on_tick is not None:
                on_tick(tick, self)
            tick += 1
            deadline += period
            if time.monotonic_ns() - deadline > 20 * period:   # stalled: do not burst to catch up
                deadline = time.monotonic_ns()
        time.sleep(0.1)                              # let in-flight frames land
        self.link.poll()
        if self.peer_proc is not None and cs:        # our own peer acknowledges: wait for the rest
            self._wait_acked(lambda: self.last_ack >= cs[-1])
        return self._finish(pb, vt, vq, ct, cs, cq, ok, ci, cp)

    def _wait_acked(self, done) -> bool:
        """Wait (polling the link) until done() holds under the lock, or the peer's ack has not
        moved for ACK_STALL_S. True when done() held."""
        ack, since = self.last_ack, time.monotonic_ns()
        while True:
            with self.lock:
                if done():
                    return True
                now_ack = self.last_ack
            now = time.monotonic_ns()
            if now_ack != ack:
                ack, since = now_ack, now
            elif now - since > ACK_STALL_S * 1e9:
                return False
            self.link.poll()
            time.sleep(0.001)

    def _flow_control(self) -> None:
        """Back-pressure: wait while max_in_flight commands are unacknowledged (see __init__)."""
        if self.max_in_flight is None:
            return
        with self.lock:
            if len(self.sent_at) < self.max_in_flight or self._flow_off_at == self.last_ack:
                return
        t = time.monotonic_ns()
        if not self._wait_acked(lambda: len(self.sent_at) < self.max_in_flight):
            self._flow_off_at = self.last_ack         # not acknowledging: go on until it does again
        self.flow_wait_ns += time.monotonic_ns() - t

    def _refuse_out_of_limits(self, plan: np.ndarray) -> np.ndarray:
        """Waypoints outside the joint limits are refused before anything is sent: each is
        recorded as a fault and replaced by the last valid pose (the robot holds there)."""
        out = np.array(plan, dtype=np.float64)
        now = time.monotonic_ns()
        last = None
        for i, q in enumerate(out):
            bad = limits_violation(q, self.ch.lower, self.ch.upper, C.FRAME_JOINTS)
            if bad is None:
                last = q.copy()
                continue
            self.faults.append((now, f"command refused before sending (waypoint {i}): {bad}"))
            self.refused_plan += 1
            if last is None:
                raise BadInput(f"the first waypoint of the trajectory is outside the joint limits: {bad}")
            out[i] = last
        return out

    def _stop_peer(self) -> dict:
        if self.peer_proc is None:
            return {}
        try:
            self.peer_proc.stdin.close()
            self.peer_proc.wait(10)
        except subprocess.TimeoutExpired:
            self.peer_proc.kill()
            self.peer_proc.wait()
        self.peer_proc = None
        if self.peer_record.exists():
            import json

            with np.load(self.peer_record) as z:
                meta = json.loads(str(z["meta"]))
                meta["rx"] = np.stack([z["seq"], z["sent_ns"], z["recv_ns"]], axis=1) if len(z["seq"]) else \
                    np.zeros((0, 3), np.int64)
                if "meas_t" in z.files:
                    meta["measured"] = (z["meas_t"].astype(np.int64), z["meas_q"].reshape(-1, 7))
            return meta
        return {}

    def close(self) -> dict:
        if self.cfg.transport == "ads" and self.link is not None:
            self.link.close()                        # ADS: leave the PLC before it goes away
            self.link = None
        meta = self._stop_peer()                     # MQTT: peer first, nothing sent to a closed link
        if self.link is not None:
            time.sleep(0.05)                         # its last states are still on the wire
            self.link.poll()
            self.link.close()
            self.link = None
        self._tmp.cleanup()
        return meta

    def _finish(self, pb, vt, vq, ct, cs, cq, ok, ci, cp) -> TwinRecording:
        reconnects = getattr(self.link, "reconnects", 0)
        meta = self.close()
        with self.lock:
            rx = np.array(list(zip(self.rx_seq, self.rx_sent, self.rx_t)), np.int64).reshape(-1, 3)
            lat = {C.DIR_STATE: rx, C.DIR_ROUNDTRIP: np.array(self.rt, np.int64).reshape(-1, 3)}
            if "rx" in meta:
                lat[C.DIR_COMMAND] = meta.pop("rx")
            stats = {"commands_sent": len(cs), "commands_not_accepted": int(np.sum(~np.array(ok, bool))),
                     "states_received": len(self.rx_t), "malformed_state": self.malformed_state,
                     "malformed_command": int(meta.get("malformed", 0)),
                     "refused_command": int(meta.get("refused", 0)),
                     "refused_before_sending": self.refused_plan,
                     "states_sent": int(meta.get("state_sent", -1)),
                     "reconnects_virtual": int(reconnects), "reconnects_physical": int(meta.get("reconnects", 0)),
                     "pca_triggers": pb.triggers, "transport": self.cfg.transport,
                     "flow_control_wait_s": self.flow_wait_ns * 1e-9,
                     "fault_dropped": int(meta.get("fault_dropped", 0)),
                     "states_skipped": int(meta.get("state_skipped", 0))}
            mt, mq = meta.pop("measured", (np.zeros(0, np.int64), np.zeros((0, 7))))
            faults = sorted(self.faults) + [(0, f"physical: {t}") for t in meta.get("faults", [])]
            ch = self.ch
            return TwinRecording(
                names=ch.names, virtual_t=np.array(vt, np.int64), virtual_q=np.array(vq).reshape(-1, 7),
                command_t=np.array(ct, np.int64), command_seq=np.array(cs, np.int64),
                command_q=np.array(cq).reshape(-1, 7), command_sent=np.array(ok, bool),
                physical_t=np.array(self.rx_t, np.int64), physical_q=np.array(self.rx_q).reshape(-1, 7),
                state_seq=np.array(self.rx_seq, np.int64), latency=lat, pca_events=list(pb.events),
                faults=faults, stats=stats, peer_meta=meta,
                command_index=np.array(ci, np.int64), command_pass=np.array(cp, np.int64),
                segments=list(self.segments), measured_t=mt, measured_q=mq)


def run_session(cfg: TwinRunConfig, plan: np.ndarray, on_tick=None, segments=None) -> TwinRecording:
    """Broker (given, from the environment, or embedded), physical process, control loop."""
    from contextlib import ExitStack

    from cbtools.twin.broker import embedded_broker
    from cbtools.twin.transport import check_reachable

    with ExitStack() as stack:
        addr = None
        window = None
        if cfg.transport == "mqtt":
            ep = cfg.mqtt_endpoint()                 # reads $CBTOOLS_MQTT_* and the password file now
            if ep is not None:
                ep.ssl_context()                     # bad CA / client certificate files: fail before starting
                check_reachable(ep.url.addr, "MQTT broker", where=str(ep.url))
                addr = ep
            else:
                addr = stack.enter_context(embedded_broker())
                # amqtt (pure Python, one process) falls behind on a loaded machine and queues
                # frames without bound: flow control keeps them in step (a real broker: off)
                window = max(1, int(EMBEDDED_WINDOW_S * cfg.effective_rate))
        runner = TwinRunner(cfg, plan, segments, max_in_flight=window)
        try:
            runner.connect(addr)
        except BaseException:
            runner.close()
            raise
        try:
            return runner.run(on_tick)
        except BaseException:
            runner.close()
            raise
