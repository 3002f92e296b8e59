import struct
import time

import numpy as np
import pytest

from cbtools.twin.ads import AdsLink, StandInPlc
from cbtools.twin.codec import Frame, LosslessCodec
from cbtools.twin.transport import TransportError

HNDBYNAME = 0xF003


@pytest.fixture
def plc():
    got = []
    p = StandInPlc(lambda payload, t: got.append((payload, t)))
    p.got = got
    yield p
    p.close()


def test_ads_round_trip_by_cached_handles(plc):
    c = LosslessCodec()
    with AdsLink(plc.ip, on_payload=lambda *a: None) as link:
        frames = [Frame(i, time.monotonic_ns(), -1, tuple(np.random.default_rng(i).normal(size=7))) for i in range(200)]
        for f in frames:
            assert link.send(c.encode(f))
        assert [c.decode(p) for p, _ in plc.got] == frames          # bit-exact, in order, none lost
        state = Frame(7, 123, 199, (0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 1.25))
        plc.write_state(c.encode(state))
        assert c.decode(link.read_state()) == state
        seen = []
        link._on_payload = lambda p, t: seen.append(p)
        link.poll(); link.poll()
        assert len(seen) == 1                                        # polling reports changes only
    # two symbol lookups at connect, none per call
    lookups = [r for r in plc.server.request_history
               if struct.unpack("<H", r.ams_header.command_id)[0] == 9
               and struct.unpack("<I", r.ams_header.data[:4])[0] == HNDBYNAME]
    assert len(lookups) == 2


def test_unreachable_plc_names_the_address():
    with pytest.raises(TransportError, match=r"127\.0\.0\.77:48898"):
        AdsLink("127.0.0.77", on_payload=lambda *a: None)
