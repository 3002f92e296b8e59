"""Annotation: reprojection from TF + CameraInfo, visibility from rendering, exports."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cbtools.log import LogReader
from cbtools.pose import constants as C
from cbtools.pose.annotate.annotate import visibility

from pose_logs import annotated, collected  # noqa: F401  (fixtures)


def _world_T(transforms, frame):
    """Compose the TF chain up to the root with scipy (independent of cbtools.pose.tftree)."""
    T = np.eye(4)
    while frame in transforms:
        parent, tr = transforms[frame]
        M = np.eye(4)
        r, t = tr.rotation, tr.translation
        M[:3, :3] = Rotation.from_quat([r.x, r.y, r.z, r.w]).as_matrix()
        M[:3, 3] = (t.x, t.y, t.z)
        T = M @ T
        frame = parent
    return frame, T


def test_keypoints_reproject_from_tf_and_camera_info(annotated):
    checked = 0
    with LogReader(annotated) as r:
        tf = {m.log_time_ns: m.msg for m in r.messages(C.TOPIC_TF)}
        info = {m.log_time_ns: m.msg for m in r.messages(C.TOPIC_CAMERA_INFO)}
        for m in r.messages(C.TOPIC_KEYPOINTS_2D):
            t, kp = m.log_time_ns, m.msg
            assert info[t].header.frame_id == kp.header.frame_id == C.CAMERA_OPTICAL_FRAME
            edges = {ts.child_frame_id: (ts.header.frame_id, ts.transform) for ts in tf[t].transforms}
            root, world_T_cam = _world_T(edges, info[t].header.frame_id)
            P = np.asarray(info[t].p).reshape(3, 4)
            for i, name in enumerate(kp.names):
                root2, world_T_kp = _world_T(edges, name)
                assert root == root2 == C.WORLD_FRAME
                p_cam = np.linalg.solve(world_T_cam, world_T_kp[:, 3])
                uvw = P @ p_cam
                u, v = uvw[:2] / uvw[2]
                assert abs(u - kp.x[i]) < 0.5 and abs(v - kp.y[i]) < 0.5
                checked += 1
    assert checked == 32 * len(C.KEYPOINTS)


def test_visible_keypoints_sit_on_machine_pixels(annotated):
    """Visibility 2 is backed by the rendering: the pixel shows the machine or nothing nearer."""
    from cbtools.pose.messages import decode_image
    with LogReader(annotated) as r:
        seg = {m.log_time_ns: decode_image(m.msg) for m in r.messages(C.TOPIC_SEGMENTATION)}
        kps = list(r.messages(C.TOPIC_KEYPOINTS_2D))
    codes = np.concatenate([np.frombuffer(m.msg.visibility, np.uint8) for m in kps])
    assert (codes == C.VIS_VISIBLE).mean() > 0.5
    on_machine = []
    for m in kps:
        vis = np.frombuffer(m.msg.visibility, np.uint8)
        for i in np.flatnonzero(vis == C.VIS_VISIBLE):
            lab = seg[m.log_time_ns][int(round(m.msg.y[i])), int(round(m.msg.x[i]))]
            on_machine.append(1 <= lab < 100)
    assert np.mean(on_machine) > 0.8


def test_visibility_rules():
    depth = np.full((4, 4), 10.0)
    labels = np.full((4, 4), 7, dtype=np.uint8)       # something (label 7) at 10 m everywhere
    labels[0, 0] = 3                                  # the keypoint's own link at (0, 0)
    uv = np.array([[0.0, 0.0], [2.0, 2.0], [2.0, 2.0], [9.0, 1.0], [1.0, 1.0]])
    z = np.array([10.3, 12.0, 9.0, 5.0, -1.0])
    vis = visibility(uv, z, depth, labels, [{3}, {3}, {3}, {3}, {3}], np.full(5, 0.5))
    # own link 0.3 m in front: visible; other surface 2 m in front: occluded; keypoint in front
    # of the surface: visible; outside the image / behind the camera: outside
    assert vis.tolist() == [2, 1, 2, 0, 0]


def test_truck_between_camera_and_bucket_occludes_it():
    from cbtools.pose.annotate.annotate import annotate_frame
    from cbtools.sim.camera import Pinhole, link_to_optical, look_at
    from cbtools.sim.excavator import make_rig
    from cbtools.sim.excavator_scene import DEFAULT_LIGHT, Scene
    from cbtools.sim.excavator_world import World

    rig = make_rig("excavator")
    cam = Pinhole(96, 96, vfov_deg=50.0)
    q = rig.joint_angles(np.array([[0.0, *rig.poses["dump"]]]))
    frames = {k: v[0] for k, v in rig.fk(q).items()}
    tip = frames["bucket_tip"][:3, 3]
    eye = tip + np.array([0.0, -16.0, -1.6])  # the line of sight passes the truck bed at ~2.5 m
    T_opt = link_to_optical(look_at(eye, np.array([3.0, 0.0, 3.0])))
    world = World(rig, cam)
    try:
        world.set_joints({k: v[0] for k, v in q.items()})
        owners = [{rig.links.index(o) + 1 for o in kp.owners} for kp in rig.keypoints]
        radius = np.array([kp.radius for kp in rig.keypoints])
        pts = np.stack([np.linalg.solve(T_opt, frames[k][:, 3])[:3] for k in C.KEYPOINTS])
        results = {}
        for name, truck in (("clear", None), ("truck", (tip[0], tip[1] - 6.0, 0.0))):
            world.set_scene(Scene(truck, (), (), None, (0.5, 0.4, 0.3, 1.0), None, dict(DEFAULT_LIGHT)))
            _rgb, depth, labels = world.render(T_opt)
            results[name] = annotate_frame(pts, cam.P, depth, labels, owners, radius, np.arange(1, 6))
            if truck is not None:
                col, row = np.round(results[name].uv[3]).astype(int)
                assert labels[row, col] == C.LABEL_TRUCK
    finally:
        world.close()
    tip_i = C.KEYPOINTS.index("bucket_tip")
    assert results["clear"].visibility[tip_i] == C.VIS_VISIBLE
    assert results["truck"].visibility[tip_i] == C.VIS_OCCLUDED


def test_exports_follow_appendix_a(annotated):
    with LogReader(annotated) as r:
        mpii = json.loads(r.attachment(C.ATTACH_MPII).data)
        h36m = json.loads(r.attachment(C.ATTACH_H36M).data)
        kp = [m.msg for m in r.messages(C.TOPIC_KEYPOINTS_2D)]
        kp3 = [m.msg for m in r.messages(C.TOPIC_KEYPOINTS_3D)]
    assert len(mpii) == len(kp) == 32
    rec = mpii[0]
    assert {"img_paths", "joint_self", "objpos", "scale_provided", "isValidation"} <= set(rec)
    assert len(rec["joint_self"]) == 4 and all(len(j) == 3 for j in rec["joint_self"])
    assert rec["scale_provided"] == pytest.approx((rec["bbox"][3] - rec["bbox"][1] + 1) / 200)
    assert rec["objpos"] == pytest.approx([(rec["bbox"][0] + rec["bbox"][2]) / 2,
                                           (rec["bbox"][1] + rec["bbox"][3]) / 2])
    assert len(h36m["Y2d"][0]) == 8 and len(h36m["Y3d"][0]) == 12 and len(h36m["camPose"][0]) == 6
    assert np.allclose(h36m["Y3d"][0][2::3], kp3[0].z)
    # the split is by camera pose: runs are wholly train or wholly validation
    split = {}
    for m in kp:
        split.setdefault(m.run, set()).add(m.is_validation)
    assert all(len(s) == 1 for s in split.values()) and {True, False} == set().union(*split.values())
