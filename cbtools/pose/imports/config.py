"""The config of import-images; field names are the CLI flags and pipeline keys."""

from __future__ import annotations

from dataclasses import dataclass

from cbtools.errors import BadInput
from cbtools.pose.checks import check_range

FPS_RANGE_HZ = (1e-3, 1e6)
"""--fps of import-images (image times stay within int64 ns for MAX_IMPORT_IMAGES images)."""


def _path_text(flag: str, value: str) -> None:
    if "\0" in value:
        raise BadInput(f"{flag} {value!r}: a path may not contain a NUL character")


@dataclass(frozen=True)
class ImportConfig:
    annotations: str = ""
    """MPII-style JSON annotation file; '' = annotations_mpii.json inside the folder."""
    imu_csv: str = ""
    """Optional IMU CSV: t (s), imu (cabin|boom|stick|bucket), qx, qy, qz, qw, wx, wy, wz, ax, ay, az."""
    fps: float = 10.0
    """Frame rate used for image times when the annotation has no stamp_ns, Hz."""

    def __post_init__(self) -> None:
        check_range("--fps", self.fps, *FPS_RANGE_HZ, what="the image rate (Hz)")
        _path_text("--annotations", self.annotations)
        _path_text("--imu-csv", self.imu_csv)
