"""The bulk IMU encoder matches the schema codec byte for byte."""

import numpy as np

from cbtools.log import default_registry
from cbtools.log.cdr import codec_for
from cbtools.pose.messages import IMU, imu_message, imu_records


def test_imu_records_equal_the_codec():
    codec = codec_for(IMU, default_registry())
    rng = np.random.default_rng(0)
    for frame in ("excavator/boom", "bucket", "kr120/link_1x"):
        t = np.array([0, 1_500_000_001, 3_999_999_999_999])
        q, w, a = rng.normal(size=(3, 4)), rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
        recs = imu_records(frame, t, q, w, a, 1e-4, 2e-5, 3e-3)
        for i in range(3):
            msg = imu_message(int(t[i]), frame, q[i], w[i], a[i], 1e-4, 2e-5, 3e-3)
            assert recs[i] == codec.encode(msg)
