"""Bad input to the pose stages: one clear line, exit 2, no output left behind."""

from pose_logs import annotated, collected  # noqa: F401  (fixtures)


def _one_line(res):
    lines = [ln for ln in res.stderr.strip().splitlines() if ln.strip()]
    assert res.returncode == 2, res.stderr
    assert len(lines) == 1 and "Traceback" not in res.stderr
    return lines[0]


def test_unknown_machine(cli, tmp_path):
    line = _one_line(cli("collect-excavator", "--machine", "bulldozer", "-o", tmp_path / "x.mcap"))
    assert "bulldozer" in line and "excavator, kuka-bucket" in line


def test_zero_frames(cli, tmp_path):
    assert "at least 1 frame" in _one_line(cli("collect-excavator", "--frames", "0", "-o", tmp_path / "x.mcap"))


def test_camera_pose_that_sees_nothing(cli, tmp_path):
    out = tmp_path / "x.mcap"
    # 30 m up, looking straight up at the sky
    line = _one_line(cli("collect-excavator", "--frames", "2", "--size", "32", "--camera-pose",
                         "0,0,30,0,-1.5707,0", "-o", out, "--quiet"))
    assert "sees nothing of the excavator" in line and "0,0,30,0,-1.5707,0" in line
    assert not out.exists() and not out.with_name("x.mcap.partial").exists()


def test_malformed_camera_pose(cli, tmp_path):
    assert "X,Y,Z,yaw,pitch,roll" in _one_line(cli("collect-excavator", "--camera-pose", "1,2",
                                                   "-o", tmp_path / "x.mcap"))


def test_annotate_needs_a_collected_log(cli, tmp_path, collected):
    from cbtools.stage import run_stage

    plain = tmp_path / "plain.mcap"
    run_stage("filter", [collected], plain, {"include": ["/imu/.*"]})
    line = _one_line(cli("annotate", plain, "-o", tmp_path / "a.mcap"))
    assert "/camera/camera_info" in line and "not in the log" in line


def test_unknown_camera_mode(cli, tmp_path):
    line = _one_line(cli("collect-excavator", "--machine", "kuka-bucket", "--camera-modes", "drone45",
                         "-o", tmp_path / "x.mcap"))
    assert "'drone45'" in line and "arm" in line


def test_occlude_too_few_frames(cli, tmp_path, collected):
    line = _one_line(cli("occlude", collected, "-o", tmp_path / "o.mcap"))
    assert "16 frames" in line


def test_commands_are_registered(cli):
    res = cli("--help")
    for name in ("collect-excavator", "annotate", "occlude", "import-images"):
        assert name in res.stdout
