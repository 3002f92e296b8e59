"""Generalized cylinder from aligned demonstrations (§3.5.1-3.5.3, Eq 3.11-3.12, 3.16-3.19).

API (stable)
------------
build_gc(aligned, *, n_angles=64, section_window=10, orientation_window=7,
         object_size=(0.595, 0.595, 0.01), plane_axis=(0, 0, 1), tangent_window=2) -> GC
    aligned : (M, n, 7) aligned demos, xyz [m] + quaternion xyzw, one frame (M >= 2).
GC.boundary() -> (n, A, 3)      sampled cross-section curves, world frame
GC.radius_at(theta) -> (n,)     boundary radius of every cross-section at angle theta
GC.locate(p) -> Location        which cross-section holds p, its eta and theta
GC.translated(offset) -> GC     the same cylinder moved by offset (Algorithm 3, translate)
rotation_minimizing_frames(curve, tangents) -> (n, 3, 3)
(cross-sections: cbtools.lfd.gc.sections)

Conventions: ``frames[s]`` is world_R_section with columns [v, xi, t] (normal, binormal,
tangent), a proper rotation (det +1; [N, N x T, T] would be left-handed). Frames are
rotation-minimizing (double reflection, Wang et al. 2008), so they never flip on straight
segments the way Frenet frames do. A cross-section's boundary is a closed periodic cubic
spline through the demos' points, ordered by angle in its normal plane; it is stored as its
radius from Gamma along ``angles`` (the sampled boundary of the message).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from cbtools.lfd import quat as Q
from cbtools.lfd.gc.sections import section_curves, section_points


@dataclass(frozen=True)
class GCParams:
    n_angles: int = 64
    """Samples of each cross-section boundary over [0, 2 pi)."""
    section_window: int = 10
    """Half window (samples) in which each demo's crossing of a cross-section plane is sought."""
    orientation_window: int = 7
    """Half window (samples) of the quaternion average at each cross-section."""
    object_size: tuple[float, float, float] = (0.595, 0.595, 0.01)
    """Carried object's bounding box (m), its own frame; half its diagonal sets the critical zone."""
    plane_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """Object axis that is the installation plane's normal once installed (object frame)."""
    tangent_window: int = 2
    """Half window (samples) of the central difference giving the directrix tangent."""
    tangent_length: float = 0.05
    """Half window (m of directrix arc) the tangent's difference reaches at least."""
    curve_samples: int = 64
    """Samples of each closed cross-section spline (for its area and its radii)."""
    hull: bool = True
    """Thread the boundary through the demos on the convex hull only (interior ones enclosed)."""
    insertion: str = "band"
    """Where the insertion point is sought: 'band' (the minimum-area cross-section on the way
    through the installation plane, ``insertion_index``) or 'min' (Algorithm 2 literally: the
    global minimum of Eq 3.16 over every cross-section)."""

    def __post_init__(self):
        from cbtools.lfd.checks import number

        number("n_angles", self.n_angles, 8, 4096, integer=True)
        number("section_window", self.section_window, 0, 10_000, integer=True)
        number("orientation_window", self.orientation_window, 0, 10_000, integer=True)
        number("tangent_window", self.tangent_window, 1, 10_000, integer=True)
        number("tangent_length", self.tangent_length, 0, 10, unit="m")
        number("curve_samples", self.curve_samples, 8, 4096, integer=True)
        if not isinstance(self.hull, bool):
            raise ValueError(f"hull must be true or false, got {self.hull!r}")
        if self.insertion not in ("band", "min"):
            raise ValueError(f"insertion must be 'band' or 'min', got {self.insertion!r}")
        for name in ("object_size", "plane_axis"):
            v = getattr(self, name)
            try:
                a = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                a = np.array([np.nan])
            if isinstance(v, str) or a.shape != (3,) or not np.isfinite(a).all():
                raise ValueError(f"{name} must be three finite numbers, got {v!r}")
        if min(self.object_size) <= 0 or max(self.object_size) > 100:
            raise ValueError(f"object_size must be three lengths in (0, 100] m, got {self.object_size}")
        if np.linalg.norm(self.plane_axis) < 1e-9:
            raise ValueError(f"plane_axis must be a non-zero vector, got {self.plane_axis}")


@dataclass(frozen=True)
class Location:
    index: int
    """Cross-section whose plane is nearest to the point (among those whose boundary holds it)."""
    eta: float
    """Eq 3.14 similarity ratio |p Gamma| / |g Gamma| at that cross-section (<= 1 inside)."""
    theta: float
    """Angle of the point in the cross-section's (v, xi) plane (rad)."""
    plane_distance: float
    """Distance of the point from that cross-section's plane (m)."""
    inside: bool


@dataclass(frozen=True)
class GC:
    directrix: np.ndarray
    """(n, 3) Eq 3.12 centre axis Gamma(s), the mean of the demos (m, input frame)."""
    frames: np.ndarray
    """(n, 3, 3) world_R_section, columns [v, xi, t]."""
    angles: np.ndarray
    """(A,) boundary sample angles (rad) in the (v, xi) plane."""
    radii: np.ndarray
    """(n, A) boundary radius (m) at each angle."""
    section_points: np.ndarray
    """(M, n, 3) where each demo crosses each cross-section plane (m, input frame)."""
    areas: np.ndarray
    """(n,) Eq 3.16 cross-section areas (m^2)."""
    insertion_index: int
    """Minimum-area cross-section (the insertion point)."""
    critical_indices: np.ndarray
    """(K,) cross-sections with a critical orientation (§3.5.3), ascending."""
    critical_orientations: np.ndarray
    """(K, 4) xyzw, Eq 3.17-3.19 average at each critical index."""
    mean_orientations: np.ndarray
    """(n, 4) xyzw average orientation of the demos at every cross-section."""
    plane_point: np.ndarray
    """(3,) a point of the installation plane (the directrix end)."""
    plane_normal: np.ndarray
    """(3,) unit normal of the installation plane."""
    demos: np.ndarray
    """(M, n, 7) the aligned demos the cylinder was built from."""
    params: GCParams = field(default_factory=GCParams)

    @property
    def n(self) -> int:
        return len(self.directrix)

    def boundary(self) -> np.ndarray:
        """(n, A, 3) boundary points, Eq 3.11: G = Gamma + x v + y xi."""
        x = self.radii * np.cos(self.angles)
        y = self.radii * np.sin(self.angles)
        return (self.directrix[:, None, :] + x[..., None] * self.frames[:, None, :, 0]
                + y[..., None] * self.frames[:, None, :, 1])

    def radius_at(self, theta, rows: slice | np.ndarray = slice(None)) -> np.ndarray:
        """Boundary radius at angle theta (scalar, or one per row) of cross-sections ``rows``."""
        a = len(self.angles)
        r = self.radii[rows]
        f = (np.asarray(theta, float) % (2 * np.pi)) / (2 * np.pi) * a
        i0 = np.floor(f).astype(int) % a
        u = f - np.floor(f)
        if np.ndim(theta) == 0:
            return (1 - u) * r[..., i0] + u * r[..., (i0 + 1) % a]
        k = np.arange(len(r))
        return (1 - u) * r[k, i0] + u * r[k, (i0 + 1) % a]

    def local(self, p: np.ndarray, s: int) -> np.ndarray:
        """Coordinates (x, y, z) of point p in cross-section s's frame."""
        return self.frames[s].T @ (np.asarray(p, float) - self.directrix[s])

    def locate(self, p: np.ndarray, plane_tol: float | None = None) -> Location:
        """Where p sits: the nearest cross-section plane (within plane_tol) whose boundary holds p.

        plane_tol defaults to the largest directrix step, so a point on a plane is found.
        """
        p = np.asarray(p, float)
        d = p - self.directrix
        loc = np.einsum("nji,nj->ni", self.frames, d)  # (n, 3)
        theta = np.arctan2(loc[:, 1], loc[:, 0])
        r = np.hypot(loc[:, 0], loc[:, 1])
        a = len(self.angles)
        f = (theta % (2 * np.pi)) / (2 * np.pi) * a
        i0 = np.floor(f).astype(int) % a
        u = f - np.floor(f)
        rows = np.arange(self.n)
        g = (1 - u) * self.radii[rows, i0] + u * self.radii[rows, (i0 + 1) % a]
        eta = np.where(g > 1e-12, r / np.maximum(g, 1e-12), np.where(r > 1e-9, np.inf, 0.0))
        if plane_tol is None:
            steps = np.linalg.norm(np.diff(self.directrix, axis=0), axis=1)
            plane_tol = max(float(steps.max(initial=0.0)), 1e-6)
        pd = np.abs(loc[:, 2])
        ok = (eta <= 1.0 + 1e-9) & (pd <= plane_tol)
        if ok.any():
            s = int(np.flatnonzero(ok)[np.argmin(pd[ok])])
            return Location(s, float(eta[s]), float(theta[s]), float(pd[s]), True)
        s = int(np.argmin(np.linalg.norm(d, axis=1)))  # outside: report the nearest section
        return Location(s, float(eta[s]), float(theta[s]), float(pd[s]), False)

    def translated(self, offset: np.ndarray) -> GC:
        """The same cylinder moved by offset (m): Algorithm 3's translate(D, p_t)."""
        o = np.asarray(offset, float).reshape(3)
        demos = self.demos.copy()
        demos[..., :3] += o
        return replace(self, directrix=self.directrix + o, section_points=self.section_points + o,
                       plane_point=self.plane_point + o, demos=demos)


def tangents(curve: np.ndarray, half: int, length: float = 0.0) -> np.ndarray:
    """Unit tangents (n, 3) by central differences over at least +-half samples and at least
    +-length of arc.

    Where the demos only turn the object in place the mean barely moves and a difference of
    neighbouring samples is noise; reaching ``length`` of arc each way keeps the frames from
    spinning there. Stalls shorter than that borrow the previous tangent.
    """
    n = len(curve)
    i = np.arange(n)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))])
    lo = np.minimum(np.maximum(i - half, 0), np.searchsorted(arc, arc - length, side="right") - 1)
    hi = np.maximum(np.minimum(i + half, n - 1), np.searchsorted(arc, arc + length, side="left"))
    d = curve[np.clip(hi, 0, n - 1)] - curve[np.clip(lo, 0, n - 1)]
    norm = np.linalg.norm(d, axis=1)
    good = norm > 1e-12
    if not good.any():
        raise ValueError("the mean of the demonstrations never moves; no cross-sections exist")
    src = np.where(good, i, -1)
    fwd = np.maximum.accumulate(src)
    first = int(np.flatnonzero(good)[0])
    fwd[fwd < 0] = first
    return d[fwd] / norm[fwd, None]


def rotation_minimizing_frames(curve: np.ndarray, tan: np.ndarray) -> np.ndarray:
    """Double-reflection rotation-minimizing frames (Wang et al. 2008), (n, 3, 3) [v, xi, t]."""
    n = len(curve)
    t0 = tan[0]
    e = np.eye(3)[int(np.argmin(np.abs(t0)))]
    r = e - np.dot(e, t0) * t0
    r /= np.linalg.norm(r)
    rs = np.empty((n, 3))
    rs[0] = r
    c = curve.tolist()
    tl = tan.tolist()
    rx, ry, rz = r
    for i in range(n - 1):
        v1 = (c[i + 1][0] - c[i][0], c[i + 1][1] - c[i][1], c[i + 1][2] - c[i][2])
        c1 = v1[0] * v1[0] + v1[1] * v1[1] + v1[2] * v1[2]
        ti, tn = tl[i], tl[i + 1]
        if c1 > 1e-20:  # reflect r and t in the plane bisecting the chord
            k = 2.0 / c1 * (v1[0] * rx + v1[1] * ry + v1[2] * rz)
            lx, ly, lz = rx - k * v1[0], ry - k * v1[1], rz - k * v1[2]
            k = 2.0 / c1 * (v1[0] * ti[0] + v1[1] * ti[1] + v1[2] * ti[2])
            tlx, tly, tlz = ti[0] - k * v1[0], ti[1] - k * v1[1], ti[2] - k * v1[2]
        else:
            lx, ly, lz = rx, ry, rz
            tlx, tly, tlz = ti
        v2 = (tn[0] - tlx, tn[1] - tly, tn[2] - tlz)
        c2 = v2[0] * v2[0] + v2[1] * v2[1] + v2[2] * v2[2]
        if c2 > 1e-20:  # second reflection maps the reflected tangent onto the next one
            k = 2.0 / c2 * (v2[0] * lx + v2[1] * ly + v2[2] * lz)
            lx, ly, lz = lx - k * v2[0], ly - k * v2[1], lz - k * v2[2]
        # Re-orthogonalise against the next tangent (round-off and stalls).
        k = lx * tn[0] + ly * tn[1] + lz * tn[2]
        lx, ly, lz = lx - k * tn[0], ly - k * tn[1], lz - k * tn[2]
        nrm = (lx * lx + ly * ly + lz * lz) ** 0.5
        rx, ry, rz = lx / nrm, ly / nrm, lz / nrm
        rs[i + 1] = (rx, ry, rz)
    xi = np.cross(tan, rs)  # xi = t x v, so v x xi = t and det [v, xi, t] = +1
    return np.stack([rs, xi, tan], axis=2)


def insertion_index(areas: np.ndarray, plane_dist: np.ndarray | None = None,
                    band: float = 0.0) -> int:
    """The insertion point: the minimum-area cross-section on the way through the plane.

    Demos that end on one target make the last cross-sections the narrowest of all, but the
    insertion point of §3.5.2 is the narrowing they all pass through on the way. With the
    signed distance of the directrix to the installation plane (start side negative): when
    the directrix goes more than 5% of ``band`` beyond the plane, the search runs from where
    it enters the band (|distance| <= band) to its farthest point beyond the plane. Otherwise
    it trims each end while the (lightly smoothed) area keeps shrinking towards it, and with
    no interior minimum falls back to the global one.
    """
    n = len(areas)
    if plane_dist is not None and band > 0:
        d = plane_dist if plane_dist[0] <= 0 else -plane_dist
        beyond = np.flatnonzero(d > 0.05 * band)
        if len(beyond):
            first = int(beyond[0])
            peak = first + int(np.argmax(d[first:]))
            outside = np.flatnonzero(d[:first] < -band)
            lo = int(outside[-1]) + 1 if len(outside) else 0
            return lo + int(np.argmin(areas[lo:peak + 1]))
    w = max(1, n // 100)
    sm = np.convolve(np.pad(areas, w, mode="edge"), np.ones(2 * w + 1) / (2 * w + 1), "valid")
    hi = n - 1
    while hi > 0 and sm[hi - 1] >= sm[hi]:
        hi -= 1
    lo = 0
    while lo < n - 1 and sm[lo + 1] >= sm[lo]:
        lo += 1
    if lo >= hi:
        return int(np.argmin(areas))
    return int(lo + np.argmin(areas[lo:hi + 1]))


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def build_gc(aligned: np.ndarray, params: GCParams | None = None, **kw) -> GC:
    """Encode aligned demos (M, n, 7) as a generalized cylinder (Algorithm 1 + Algorithm 2)."""
    p = params or GCParams(**kw)
    demos = np.array(aligned, dtype=float)
    if demos.ndim != 3 or demos.shape[2] != 7:
        raise ValueError(f"aligned demos must be (M, n, 7), got shape {demos.shape}")
    m, n, _ = demos.shape
    if m < 2:
        raise ValueError(f"need at least two demonstrations, got {m}")
    if n < 2:
        raise ValueError(f"need at least two samples per demonstration, got {n}")
    if not np.isfinite(demos).all():
        raise ValueError("aligned demonstrations contain NaN or infinite values")
    demos[..., 3:] = Q.normalize(demos[..., 3:])

    curve = demos[..., :3].mean(axis=0)  # Eq 3.12
    tan = tangents(curve, p.tangent_window, p.tangent_length)
    frames = rotation_minimizing_frames(curve, tan)
    sp = section_points(demos[..., :3], curve, tan, p.section_window)
    loc = np.einsum("sji,msj->msi", frames[:, :, :2], sp - curve[None])  # (M, n, 2)
    angles = np.arange(p.n_angles) * (2 * np.pi / p.n_angles)
    radii, areas = section_curves(loc.transpose(1, 0, 2), angles, p.curve_samples, p.hull)
    q_mean = Q.windowed_eigen_mean(demos[..., 3:], p.orientation_window)  # Eq 3.17-3.19
    normal = quat_to_matrix(q_mean[-1]) @ np.asarray(p.plane_axis, float)
    normal /= np.linalg.norm(normal)
    half_diag = 0.5 * float(np.linalg.norm(p.object_size))
    plane_dist = (curve - curve[-1]) @ normal
    ins = insertion_index(areas, plane_dist, half_diag) if p.insertion == "band" else int(np.argmin(areas))
    # §3.5.3: a critical orientation wherever the object is within half its bounding-box
    # diagonal of the installation plane, plus the insertion point itself.
    near = np.abs(plane_dist) <= half_diag
    near[ins] = True
    crit = np.flatnonzero(near)
    return GC(directrix=curve, frames=frames, angles=angles, radii=radii, section_points=sp,
              areas=areas, insertion_index=ins, critical_indices=crit,
              critical_orientations=q_mean[crit], mean_orientations=q_mean,
              plane_point=curve[-1].copy(), plane_normal=normal, demos=demos, params=p)
