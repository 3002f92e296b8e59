"""The §2.6.3 occlusion protocol: pure plan, and the stage over a collected trajectory."""

import numpy as np
import pytest

from cbtools.log import LogReader
from cbtools.pose import constants as C
from cbtools.pose.messages import decode_image
from cbtools.pose.occlude.occlude import bucket_rect, imu_gaps, protocol, select_points


def test_protocol_matches_the_paper():
    imu, img = protocol(16)
    p = np.arange(1, 17)
    assert p[imu & ~img].tolist() == [4, 5, 6]
    assert p[img & ~imu].tolist() == [10, 11, 12]
    assert p[img & imu].tolist() == [13, 14, 15, 16]
    assert p[~img & ~imu].tolist() == [1, 2, 3, 7, 8, 9]


def test_gaps_cover_the_missing_points_only():
    t = np.arange(16) * 2.0
    imu, _ = protocol(16)
    gaps = imu_gaps(t, imu)
    assert gaps == [(5.0, 11.0), (23.0, 31.0)]  # points 4-6 and 13-16 (times 6..10, 24..30)
    assert select_points(40).tolist() == np.round(np.linspace(0, 39, 16)).astype(int).tolist()
    with pytest.raises(ValueError):
        select_points(10)


def test_bucket_rect_uses_mask_and_keypoints():
    mask = np.zeros((20, 30), dtype=bool)
    mask[5:8, 10:14] = True
    r = bucket_rect(mask, np.array([[16.0, 9.0], [np.nan, np.nan]]), margin=0.0)
    assert r.tolist() == [9, 4, 17, 10]
    assert bucket_rect(np.zeros((5, 5), bool), np.array([[50.0, 2.0]]), 0.1) is None


@pytest.fixture(scope="module")
def occluded(tmp_path_factory):
    from cbtools.stage import run_stage

    d = tmp_path_factory.mktemp("occ")
    src = d / "repeat.mcap"
    run_stage("collect-excavator", [], src, dict(machine="kuka-bucket", frames=34, size=64,
                                                  repeat_task=True, imu_rate=20.0, joint_rate=5.0), seed=2)
    out = d / "occluded.mcap"
    stats = run_stage("occlude", [src], out, {})
    return src, out, stats


def test_occlude_stage(occluded):
    src, out, stats = occluded
    assert stats["repeats"] == 2 and stats["points"] == 32 and stats["skipped_runs"] == 1
    with LogReader(src) as r:
        src_imgs = {m.log_time_ns: decode_image(m.msg) for m in r.messages(C.TOPIC_IMAGE)}
        src_joints = [m.msg.to_dict() for m in r.messages(C.TOPIC_JOINTS)]
    with LogReader(out) as r:
        events = [m.msg for m in r.messages(C.TOPIC_OCCLUSION)]
        imgs = {m.log_time_ns: decode_image(m.msg) for m in r.messages(C.TOPIC_IMAGE)}
        imu_t = np.array([m.log_time_ns for m in r.messages(C.imu_topic("bucket"))])
        joints = [m.msg.to_dict() for m in r.messages(C.TOPIC_JOINTS)]
        caps = {m.log_time_ns for m in r.messages(C.TOPIC_CAPTURE)}
    assert len(events) == len(imgs) == len(caps) == 32
    assert len(joints) == len(src_joints)  # ground truth kept
    for e in events:
        t = e.header.stamp.sec * 10**9 + e.header.stamp.nanosec
        changed = np.any(imgs[t] != src_imgs[t], axis=2)
        if e.image_occluded:
            x0, y0, x1, y1 = e.rect
            assert x1 >= x0 >= 0
            assert np.all(imgs[t][y0:y1 + 1, x0:x1 + 1] == np.frombuffer(bytes(e.fill), np.uint8))
            assert not changed[:, :x0].any() and not changed[:, x1 + 1:].any()
        else:
            assert not changed.any()
        if e.imu_missing:
            a = e.imu_gap_start.sec * 10**9 + e.imu_gap_start.nanosec
            b = e.imu_gap_end.sec * 10**9 + e.imu_gap_end.nanosec
            assert a <= t <= b and not ((imu_t >= a) & (imu_t <= b)).any()
        else:
            near = np.abs(imu_t - t).min()
            assert near <= 0.05e9 + 1  # IMU still there next to clear points (20 Hz)
