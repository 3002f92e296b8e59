import socket
import time

import numpy as np
import paho.mqtt.client as mqtt
import pytest

from cbtools.twin import constants as C
from cbtools.twin.codec import FixedWidthCodec, Frame, LosslessCodec
from cbtools.twin.config import TwinRunConfig
from cbtools.twin.kinematics import chain
from cbtools.twin.mqtt import MqttLink
from cbtools.twin.planner import experiment_plan
from cbtools.twin.runner import run_session
from cbtools.twin.transport import TransportError, free_port

from twin_brokers import MOSQUITTO, Mosquitto


@pytest.fixture
def mosquitto(tmp_path):
    if MOSQUITTO is None:
        pytest.skip("mosquitto is not installed (apt-get install mosquitto; .ci/run does)")
    m = Mosquitto(tmp_path)
    m.start()
    yield m
    m.stop()


@pytest.mark.parametrize("qos", [0, 1])
def test_link_round_trip_with_nodelay(mosquitto, qos):
    got = []
    rx = MqttLink(mosquitto.addr, role="physical", send_topic="t/s", recv_topic="t/c",
                  on_payload=lambda p, t: got.append(p), qos=qos)
    tx = MqttLink(mosquitto.addr, role="virtual", send_topic="t/c", recv_topic="t/s",
                  on_payload=lambda p, t: None, qos=qos)
    try:
        for link in (rx, tx):
            assert link.client.socket().getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY) != 0
        c = LosslessCodec()
        frames = [Frame(i, time.monotonic_ns(), -1, (i * 0.1,) * 7) for i in range(50)]
        for f in frames:
            assert tx.send(c.encode(f))
        t_end = time.monotonic() + 5
        while len(got) < 50 and time.monotonic() < t_end:
            time.sleep(0.01)
        assert [c.decode(p) for p in got] == frames
    finally:
        tx.close(); rx.close()


def test_unreachable_broker_names_the_address():
    port = free_port()
    with pytest.raises(TransportError, match=f"127.0.0.1:{port}"):
        run_session(TwinRunConfig(broker=f"mqtt://127.0.0.1:{port}", duration=0.1), np.zeros((2, 7)))


def _plan(rate):
    return experiment_plan(chain("kr120"), "reach", 1.0 / rate)


def test_broker_restart_reconnects_and_records_the_gap(mosquitto):
    rate = 100.0
    cfg = TwinRunConfig(broker=mosquitto.url, rate=rate, duration=5.5, silence_s=0.2)
    restarted = {}

    def fault(tick, runner):
        if tick == 100:
            mosquitto.stop()
        elif tick == 180:
            mosquitto.start()
            restarted["seq"] = int(tick)

    rec = run_session(cfg, _plan(rate), on_tick=fault)
    s = rec.stats
    assert s["reconnects_virtual"] >= 1 and s["reconnects_physical"] >= 1
    rx = rec.latency[C.DIR_COMMAND][:, 0]
    lost = s["commands_sent"] - np.unique(rx).size
    assert lost >= 50                                   # the gap (~0.8 s at 100 Hz + reconnect) is counted
    assert s["commands_not_accepted"] > 0
    assert rx.max() > restarted["seq"] + 100            # commands flow again after the restart
    events = [e.event for e in rec.pca_events]
    assert C.EV_SILENCE in events and C.EV_SILENCE_END in events   # PCA held through the outage


def test_malformed_and_out_of_range_frames_are_counted_never_applied(mosquitto):
    rate = 100.0
    cfg = TwinRunConfig(broker=mosquitto.url, rate=rate, duration=2.0)
    cmd_topic, st_topic = cfg.topics()
    evil = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2)
    evil.connect(mosquitto.addr.host, mosquitto.addr.port)
    evil.loop_start()
    ch = chain("kr120")
    bad_pose = ch.home.copy()
    bad_pose[1] = 0.5                                   # A2 = +28.6 deg: outside -140..-5 deg
    codec = FixedWidthCodec()

    def inject(tick, runner):
        if tick == 50:
            evil.publish(cmd_topic, b"garbage").wait_for_publish()
            evil.publish(cmd_topic, codec.encode(Frame(10**6, 0, -1, tuple(bad_pose)))).wait_for_publish()
            evil.publish(st_topic, b"+nan").wait_for_publish()
            evil.publish(st_topic, codec.encode(Frame(10**6, 0, -1, tuple(bad_pose)))).wait_for_publish()

    try:
        rec = run_session(cfg, _plan(rate), on_tick=inject)
    finally:
        evil.loop_stop(); evil.disconnect()
    s = rec.stats
    assert s["malformed_command"] == 1 and s["refused_command"] == 1 and s["malformed_state"] == 2
    assert np.all(rec.physical_q[:, 1] <= ch.upper[1] + 1e-9)   # never applied, never shown
    assert any("refused" in text for _, text in rec.faults)
    assert any("malformed state" in text for _, text in rec.faults)
    assert any("out-of-range state" in text for _, text in rec.faults)
