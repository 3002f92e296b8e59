"""import-images: annotated folders in, the collection's log shape out; every skip reported."""

import json

import numpy as np
import pytest
from PIL import Image

from cbtools.errors import BadInput
from cbtools.log import LogReader
from cbtools.pose import constants as C
from cbtools.pose.messages import decode_image
from cbtools.stage import run_stage

from pose_logs import annotated, collected  # noqa: F401  (fixtures)


def _export_folder(annotated, folder):
    """Write an annotated log's images and its MPII file as a user's folder would hold them."""
    folder.mkdir()
    with LogReader(annotated) as r:
        recs = json.loads(r.attachment(C.ATTACH_MPII).data)
        imgs = [decode_image(m.msg) for m in r.messages(C.TOPIC_IMAGE)]
    for rec, img in zip(recs, imgs):
        Image.fromarray(img).save(folder / rec["img_paths"])
    (folder / C.ATTACH_MPII).write_text(json.dumps(recs))
    return recs


def test_import_round_trip_and_skips(annotated, tmp_path, capsys):
    recs = _export_folder(annotated, tmp_path / "site")
    (tmp_path / "site" / "extra.png").write_bytes((tmp_path / "site" / recs[0]["img_paths"]).read_bytes())
    (tmp_path / "site" / recs[1]["img_paths"]).write_bytes(b"not a png")
    imu = tmp_path / "imu.csv"
    imu.write_text("t,imu,qx,qy,qz,qw,wx,wy,wz,ax,ay,az\n1.0,boom,0,0,0,1,0.1,0,0,0,0,9.8\n"
                   "1.5,cabin,0,0,0.1,0.995,0,0,0,0,0,9.8\n")
    out = tmp_path / "imported.mcap"
    stats = run_stage("import-images", [tmp_path / "site"], out, {"imu_csv": str(imu)})
    assert stats == {"images": 31, "skipped": 2, "imu": 2}
    err = capsys.readouterr().err
    assert "extra.png: has no annotation record" in err and f"{recs[1]['img_paths']}: cannot be read" in err
    with LogReader(out) as r:
        skipped = [m.msg.data for m in r.messages(C.TOPIC_IMPORT_SKIPPED)]
        kps = [m.msg for m in r.messages(C.TOPIC_KEYPOINTS_2D)]
        imgs = [decode_image(m.msg) for m in r.messages(C.TOPIC_IMAGE_COMPRESSED)]
        assert [m.msg.angular_velocity.x for m in r.messages(C.imu_topic("boom"))] == [0.1]
    assert len(skipped) == 2 and len(kps) == len(imgs) == 31
    by_name = {r["img_paths"]: r for r in recs}
    for kp in kps:
        rec = by_name[kp.image_name]
        for i, (x, y, v) in enumerate(rec["joint_self"]):
            assert kp.visibility[i] == v and kp.x[i] == pytest.approx(x) and kp.y[i] == pytest.approx(y)
        assert kp.scale == pytest.approx(rec["scale_provided"])


@pytest.mark.parametrize("content, message", [
    ("{not json", "not valid JSON"),
    ("[]", "non-empty JSON list"),
    ('[{"img_paths": "a.png", "objpos": [1, 2], "scale_provided": 1}]', "lacks 'joint_self'"),
    ('[{"img_paths": "a.png", "joint_self": [[1, 2, 2]], "objpos": [1, 2], "scale_provided": 1}]',
     "has 1 joints, expected 4"),
    ('[{"img_paths": "b.png", "joint_self": [[1, 2, 2], [1, 2, 2], [1, 2, 2], [1, 2, 2]],'
     ' "objpos": [1, 2], "scale_provided": 1}]', "annotates image(s) the folder lacks: b.png"),
])
def test_bad_annotation_files(tmp_path, content, message):
    folder = tmp_path / "f"
    folder.mkdir()
    Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(folder / "a.png")
    (folder / C.ATTACH_MPII).write_text(content)
    with pytest.raises(BadInput, match=message.replace("(", r"\(").replace(")", r"\)")):
        run_stage("import-images", [folder], tmp_path / "o.mcap", {})
    assert not (tmp_path / "o.mcap").exists() and not (tmp_path / "o.mcap.partial").exists()
