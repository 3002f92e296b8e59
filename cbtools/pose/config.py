"""One frozen config per pose-dataset stage; field names are the CLI flags and pipeline keys."""

from __future__ import annotations

from dataclasses import dataclass, fields

from cbtools.errors import BadInput
from cbtools.pose.imu import ImuParams
from cbtools.sim.excavator import CAMERA_MODES, MACHINES

IMAGE_FORMATS = ("raw", "png", "jpeg")


def _campose(text: str) -> tuple[float, ...]:
    parts = [p for p in str(text).replace(" ", ",").split(",") if p]
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 6:
        raise BadInput(f"--camera-pose '{text}': expected X,Y,Z,yaw,pitch,roll "
                       "(6 comma-separated numbers: m and rad)")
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
    """Comma list of camera placements used in turn; '' = all the machine has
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

    def __post_init__(self) -> None:
        if self.machine not in MACHINES:
            raise BadInput(f"--machine '{self.machine}' is unknown; known machines: {', '.join(MACHINES)}")
        if self.frames < 1:
            raise BadInput(f"--frames {self.frames}: need at least 1 frame")
        if not 16 <= self.size <= 4096:
            raise BadInput(f"--size {self.size}: image side must be 16..4096 px")
        if self.triggers < 1:
            raise BadInput(f"--triggers {self.triggers}: need at least 1 trigger per run")
        if self.image_format not in IMAGE_FORMATS:
            raise BadInput(f"--image-format '{self.image_format}': expected one of {', '.join(IMAGE_FORMATS)}")
        if self.workers < 1:
            raise BadInput(f"--workers {self.workers}: need at least 1")
        if self.joint_rate <= 0:
            raise BadInput(f"--joint-rate {self.joint_rate}: must be > 0 Hz")
        object.__setattr__(self, "camera_pose", tuple(self.camera_pose))
        for pose in self.camera_pose:
            _campose(pose)
        known = CAMERA_MODES[self.machine]
        for mode in self.modes():
            if mode not in known:
                raise BadInput(f"--camera-modes: '{mode}' is not a camera placement of "
                               f"{self.machine}; it has: {', '.join(known)}")
        self.imu()  # validates the IMU fields (ValueError -> BadInput in the stage runner)

    def modes(self) -> tuple[str, ...]:
        given = tuple(m.strip() for m in self.camera_modes.split(",") if m.strip())
        return given or CAMERA_MODES[self.machine]

    def poses(self) -> tuple[tuple[float, ...], ...]:
        return tuple(_campose(p) for p in self.camera_pose)

    def imu(self) -> ImuParams:
        names = {f.name for f in fields(ImuParams)}
        kw = {n: getattr(self, n) for n in names if n != "rate_hz"}
        return ImuParams(rate_hz=self.imu_rate, **kw)


@dataclass(frozen=True)
class AnnotateConfig:
    val_fraction: float = 0.2
    """Fraction of runs (camera poses) in the validation split (the paper: 500 of 2,500)."""
    passthrough: bool = True
    """Copy every input message into the output, so one log holds images and labels."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.val_fraction < 1.0:
            raise BadInput(f"--val-fraction {self.val_fraction}: must be in [0, 1)")


@dataclass(frozen=True)
class OccludeConfig:
    points: int = 16
    """Protocol points per repeat (§2.6.3 uses 16; the phases scale with it)."""
    margin: float = 0.15
    """Margin added around the bucket on each side, as a fraction of its box size."""

    def __post_init__(self) -> None:
        if self.points < 4:
            raise BadInput(f"--points {self.points}: the protocol needs at least 4 points")
        if not 0.0 <= self.margin <= 2.0:
            raise BadInput(f"--margin {self.margin}: must be in [0, 2]")


@dataclass(frozen=True)
class ImportConfig:
    annotations: str = ""
    """MPII-style JSON annotation file; '' = annotations_mpii.json inside the folder."""
    imu_csv: str = ""
    """Optional IMU CSV: t (s), imu (cabin|boom|stick|bucket), qx, qy, qz, qw, wx, wy, wz, ax, ay, az."""
    fps: float = 10.0
    """Frame rate used for image times when the annotation has no stamp_ns, Hz."""

    def __post_init__(self) -> None:
        if self.fps <= 0:
            raise BadInput(f"--fps {self.fps}: must be > 0")
