"""The config of collect-excavator; field names are the CLI flags and pipeline keys."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from cbtools.errors import BadInput
from cbtools.params import param
from cbtools.pipeline import executors as X
from cbtools.pose import constants as C
from cbtools.pose.checks import check_count, check_range, human_bytes
from cbtools.pose.collect.imu import IMU_RANGES, ImuParams
from cbtools.sim.excavator import CAMERA_MODES, MACHINES

IMAGE_FORMATS = ("raw", "png", "jpeg")
VFOV_RANGE_DEG = (1.0, 170.0)
"""Vertical field of view a pinhole camera may have, degrees (cbtools.sim.camera.Pinhole)."""
SIZE_RANGE_PX = (16, 4096)
"""Image side collect-excavator renders, px."""


def _campose(text: str) -> tuple[float, ...]:
    parts = [p for p in str(text).replace(" ", ",").split(",") if p]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 6:
        raise BadInput(f"--camera-pose '{text}': expected X,Y,Z,yaw,pitch,roll "
                       "(6 comma-separated numbers: m and rad)")
    if not all(math.isfinite(v) for v in values):
        raise BadInput(f"--camera-pose '{text}': X,Y,Z,yaw,pitch,roll must be finite numbers")
    if math.dist(values[:3], (0.0, 0.0, 0.0)) > C.MAX_CAMERA_DISTANCE_M:
        raise BadInput(f"--camera-pose '{text}': the camera is more than "
                       f"{C.MAX_CAMERA_DISTANCE_M:g} m from the world origin")
    return values


@dataclass(frozen=True)
class CollectConfig:
    machine: str = "excavator"
    """Rig: excavator (20-t site machine, truck, mounds) or kuka-bucket (lab rig of §2.5.1)."""
    frames: int = 64
    """Images to collect (trigger points in all); runs = ceil(frames / triggers)."""
    size: int = 256
    """Image width and height, px."""
    triggers: int = 16
    """Trigger points per run (one work cycle seen from one camera pose)."""
    camera_modes: str = ""
    """Comma-separated list of camera placements used in turn; '' = all the machine has
    (excavator: stationary,drone45,drone70,drone90; kuka-bucket: arm)."""
    camera_pose: tuple[str, ...] = ()
    """Fixed camera poses 'X,Y,Z,yaw,pitch,roll' (camera_link in the world, m and rad,
    Appendix A camPose) used in turn instead of sampled ones."""
    vfov: float = 50.0
    """Vertical field of view, degrees."""
    randomize: bool = False
    """Domain randomisation: lighting, ground texture, machine colours, distractors."""
    repeat_task: bool = False
    """Every run repeats the same work cycle (the occlusion protocol's repeats)."""
    image_format: str = "raw"
    """raw (sensor_msgs/Image rgb8) | png | jpeg (sensor_msgs/CompressedImage)."""
    joint_rate: float = 50.0
    """Encoder (JointState) rate, Hz; every trigger instant is sampled as well."""
    workers: int = 1
    """Processes rendering runs in parallel (shards by camera pose; output is identical)."""
    executor: str = param("local", choices=X.EXECUTORS, help=X.EXECUTOR_HELP)
    ray_address: str = param("", help=X.ADDRESS_HELP)
    imu_rate: float = ImuParams.rate_hz
    """IMU output rate, Hz."""
    gyro_noise: float = ImuParams.gyro_noise
    """Gyro white-noise density, rad/s/sqrt(Hz)."""
    gyro_bias_rw: float = ImuParams.gyro_bias_rw
    """Gyro bias random-walk density, rad/s^2/sqrt(Hz)."""
    gyro_bias_init: float = ImuParams.gyro_bias_init
    """Std of the gyro turn-on bias, rad/s."""
    accel_noise: float = ImuParams.accel_noise
    """Accelerometer white-noise density, m/s^2/sqrt(Hz)."""
    accel_bias_rw: float = ImuParams.accel_bias_rw
    """Accelerometer bias random-walk density, m/s^3/sqrt(Hz)."""
    accel_bias_init: float = ImuParams.accel_bias_init
    """Std of the accelerometer turn-on bias, m/s^2."""
    attitude_noise: float = ImuParams.attitude_noise
    """White noise on the orientation output, rad per axis."""
    heading_drift: float = ImuParams.heading_drift
    """Heading drift while the magnetometer is disturbed, rad/s."""
    heading_rw: float = ImuParams.heading_rw
    """Heading-error random walk, rad/sqrt(s)."""
    heading_recover_tau: float = ImuParams.heading_recover_tau
    """Heading error recovery time constant when undisturbed, s."""
    mag_disturbance: float = ImuParams.mag_disturbance
    """Fraction of time the magnetometer is disturbed (near metal), 0..1."""
    disturbance_duration: float = ImuParams.disturbance_duration
    """Mean disturbance episode length, s."""
    dropout_rate: float = ImuParams.dropout_rate
    """IMU dropout onsets per second."""
    dropout_duration: float = ImuParams.dropout_duration
    """Mean IMU dropout length, s."""

    def redacted(self, params: dict) -> dict:
        return X.without_placement(params)   # where it ran changes no result

    def __post_init__(self) -> None:
        X.check_placement(self.executor, self.ray_address)
        if self.machine not in MACHINES:
            raise BadInput(f"--machine '{self.machine}' is unknown; known machines: {', '.join(MACHINES)}")
        if isinstance(self.frames, int) and not isinstance(self.frames, bool) and self.frames < 1:
            raise BadInput(f"--frames {self.frames}: need at least 1 frame")
        check_count("--frames", self.frames, 1, what="the number of frames")
        check_count("--size", self.size, *SIZE_RANGE_PX, what="the image side (px)")
        check_count("--triggers", self.triggers, 1, C.MAX_TRIGGERS, what="trigger points per run")
        check_range("--vfov", self.vfov, *VFOV_RANGE_DEG, what="the vertical field of view (degrees)")
        if self.image_format not in IMAGE_FORMATS:
            raise BadInput(f"--image-format '{self.image_format}': expected one of {', '.join(IMAGE_FORMATS)}")
        check_count("--workers", self.workers, 1, C.MAX_WORKERS, what="rendering processes")
        check_range("--joint-rate", self.joint_rate, 0.0, C.MAX_RATE_HZ, lo_open=True, what="the encoder rate (Hz)")
        for f in fields(ImuParams):
            name = "imu_rate" if f.name == "rate_hz" else f.name
            check_range("--" + name.replace("_", "-"), getattr(self, name), *IMU_RANGES[f.name])
        object.__setattr__(self, "camera_pose", tuple(self.camera_pose))
        for pose in self.camera_pose:
            _campose(pose)
        known = CAMERA_MODES[self.machine]
        for mode in self.modes():
            if mode not in known:
                raise BadInput(f"--camera-modes: '{mode}' is not a camera placement of "
                               f"{self.machine}; it has: {', '.join(known)}")
        self.imu()  # validates the IMU fields (ValueError -> BadInput in the stage runner)
        self.check_work()

    def check_work(self) -> None:
        """BadInput before anything is planned when the collection would be too big."""
        from cbtools.pose.collect.collect import BYTES_PER_PIXEL, estimate_collection

        est = estimate_collection(self.frames, self.triggers, self.size, self.size,
                                  self.joint_rate, self.imu_rate)
        if est.bytes > C.MAX_OUTPUT_BYTES:
            raise BadInput(
                f"--frames {self.frames} at --size {self.size}: collect-excavator would write "
                f"about {human_bytes(est.bytes)} ({self.size}x{self.size} px x {BYTES_PER_PIXEL} "
                f"bytes per frame, plus TF, encoder and IMU messages), more than the "
                f"{human_bytes(C.MAX_OUTPUT_BYTES)} limit (MAX_OUTPUT_BYTES); "
                f"collect fewer frames or smaller images")
        if est.samples > C.MAX_STREAM_SAMPLES:
            raise BadInput(
                f"--frames {self.frames} with --imu-rate {self.imu_rate:g} and --joint-rate "
                f"{self.joint_rate:g}: collect-excavator would simulate about {est.samples:,} "
                f"encoder and IMU samples ({est.sim_s:,.0f} s of machine time), more than the "
                f"{C.MAX_STREAM_SAMPLES:,} limit (MAX_STREAM_SAMPLES, held in memory); "
                f"collect fewer frames or lower the rates")

    def modes(self) -> tuple[str, ...]:
        given = tuple(m.strip() for m in self.camera_modes.split(",") if m.strip())
        return given or CAMERA_MODES[self.machine]

    def poses(self) -> tuple[tuple[float, ...], ...]:
        return tuple(_campose(p) for p in self.camera_pose)

    def imu(self) -> ImuParams:
        names = {f.name for f in fields(ImuParams)}
        kw = {n: getattr(self, n) for n in names if n != "rate_hz"}
        return ImuParams(rate_hz=self.imu_rate, **kw)
