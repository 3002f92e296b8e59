import math

import numpy as np
import pytest

from cbtools.twin.codec import FixedWidthCodec, Frame, FrameError, LosslessCodec, get_codec


def _random_frames(n, seed=0):
    rng = np.random.default_rng(seed)
    for _i in range(n):
        joints = tuple(rng.uniform(-6.0, 6.0, 6).tolist()) + (float(rng.uniform(-20.0, 20.0)),)
        yield Frame(int(rng.integers(0, 2**32)), int(rng.integers(0, 2**62)), int(rng.integers(-1, 2**31)), joints)


def test_lossless_round_trip_is_exact():
    c = LosslessCodec()
    for f in _random_frames(500):
        g = c.decode(c.encode(f))
        assert g == f
        assert all(a.hex() == b.hex() for a, b in zip(f.joints, g.joints))


def test_lossless_keeps_subnormal_and_negative_zero_bits():
    c = LosslessCodec()
    f = Frame(1, 2, -1, (5e-324, -0.0, 1e308, -1e-300, math.pi, -math.e, 1 / 3))
    g = c.decode(c.encode(f))
    assert [x.hex() for x in g.joints] == [x.hex() for x in f.joints]


def test_fixed_width_frame_has_fixed_length_and_layout():
    c = FixedWidthCodec("0.001deg")
    data = c.encode(Frame(7, 123, -1, (0.0, -math.pi / 2, 1.0, 0.0, 0.0, 0.0, 1.2345)))
    assert len(data) == FixedWidthCodec.LENGTH
    fields = data.decode().split(",")
    assert fields[0] == "0000000007" and fields[2] == "-000000001"
    assert fields[4] == "-090.000"               # A2 in KUKA degrees, sign + 3 + 3 decimals
    assert fields[9] == "+01234.5000"            # E1 in mm, four decimals
    for f in _random_frames(200, seed=1):
        assert len(c.encode(f)) == FixedWidthCodec.LENGTH


def test_fixed_width_default_is_the_seeds_reading_rad_three_decimals():
    c = FixedWidthCodec()                          # = get_codec("fixed")
    assert c.resolution == "0.001rad" and get_codec("fixed").resolution == "0.001rad"
    data = c.encode(Frame(7, 123, -1, (0.0, -math.pi / 2, 1.0, 0.00049, 0.0006, 0.0, 1.23456)))
    fields = data.decode().split(",")
    assert len(data) == FixedWidthCodec.LENGTH
    assert fields[4] == "-001.571"               # A2 = -pi/2 rad, three decimals
    assert fields[5] == "+001.000"
    assert fields[6] == "+000.000" and fields[7] == "+000.001"   # 0.00049 -> 0, 0.0006 -> 0.001 rad
    assert fields[9] == "+00001.2346"            # E1 in m, four decimals
    g = c.decode(data)
    assert g.joints[1] == pytest.approx(-1.571) and g.joints[6] == pytest.approx(1.2346)
    assert c.A_STEP_RAD == pytest.approx(1e-3) and c.E1_STEP_M == pytest.approx(1e-4)
    with pytest.raises(ValueError, match="resolution"):
        FixedWidthCodec("0.01rad")


@pytest.mark.parametrize("resolution", ["0.001rad", "0.001deg"])
def test_fixed_width_precision_is_as_documented(resolution):
    c = FixedWidthCodec(resolution)
    a_step, e_step = (1e-3, 1e-4) if resolution == "0.001rad" else (math.radians(1e-3), 1e-7)
    assert c.A_STEP_RAD == pytest.approx(a_step) and c.E1_STEP_M == pytest.approx(e_step)
    for f in _random_frames(500, seed=2):
        g = c.decode(c.encode(f))
        assert (g.seq, g.sent_ns, g.ack) == (f.seq, f.sent_ns, f.ack)
        err = np.abs(np.subtract(g.joints, f.joints))
        assert np.all(err[:6] <= c.A_STEP_RAD / 2 + 1e-12)
        assert err[6] <= c.E1_STEP_M / 2 + 1e-12


@pytest.mark.parametrize("codec", ["fixed", "lossless"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_encode_rejects_non_finite(codec, bad):
    with pytest.raises(FrameError):
        get_codec(codec).encode(Frame(0, 0, -1, (0.0, bad, 0, 0, 0, 0, 0)))


def test_fixed_width_rejects_out_of_range_on_encode():
    with pytest.raises(FrameError, match="A1"):
        FixedWidthCodec("0.001deg").encode(Frame(0, 0, -1, (math.radians(1000.0), 0, 0, 0, 0, 0, 0)))
    with pytest.raises(FrameError, match="A1"):
        FixedWidthCodec().encode(Frame(0, 0, -1, (1000.0, 0, 0, 0, 0, 0, 0)))


@pytest.mark.parametrize("garbage", [b"", b"hello", b"\x00" * FixedWidthCodec.LENGTH,
                                     b"x" * FixedWidthCodec.LENGTH])
def test_decoders_reject_garbage(garbage):
    for c in (FixedWidthCodec(), LosslessCodec()):
        with pytest.raises(FrameError):
            c.decode(garbage)


def test_fixed_width_rejects_nan_text_and_shifted_fields():
    c = FixedWidthCodec()
    good = c.encode(Frame(1, 2, 3, (0.1,) * 6 + (0.5,)))
    assert c.decode(good).seq == 1
    nan = good[:42] + b"+nan.000" + good[50:]
    assert len(nan) == len(good)
    with pytest.raises(FrameError):
        c.decode(nan)
    shifted = good[:42] + b"+0005.73" + good[50:]
    with pytest.raises(FrameError):
        c.decode(shifted)


def test_lossless_rejects_nan_payload_and_wrong_magic():
    c = LosslessCodec()
    data = bytearray(c.encode(Frame(1, 2, 3, (0.0,) * 7)))
    bad_magic = b"XXXX" + bytes(data[4:])
    with pytest.raises(FrameError, match="magic"):
        c.decode(bad_magic)
    data[-8:] = np.float64(np.nan).tobytes()
    with pytest.raises(FrameError, match="finite"):
        c.decode(bytes(data))
