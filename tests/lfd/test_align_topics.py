"""align / gc on anyone's data (issue 23): with no topic matching the glob, the error names
the PoseStamped topics there are and the --topic glob that selects them; gc on demonstrations
that were never aligned says to run align first; a successful align says what it did."""

from __future__ import annotations

import fnmatch

import pytest

from cbtools.errors import BadInput
from cbtools.lfd.demos.logio import load_demos, suggest_glob
from cbtools.lfd.gc.logio import POSE_TYPE, pose_msg
from cbtools.log import LogWriter

from cbtest import assert_clean_failure
from lfd_synth import insertion_demos, write_demos_log


def write_topics(path, topics: dict, extra: dict | None = None):
    """One PoseStamped topic per entry of `topics`; `extra`: topic -> type, one message each."""
    with LogWriter(path) as w:
        for topic, rows in topics.items():
            for k, row in enumerate(rows):
                w.write(topic, POSE_TYPE, pose_msg(row, "world", k * 20_000_000), log_time_ns=k * 20_000_000)
        for topic, schema in (extra or {}).items():
            w.write(topic, schema, {"data": "x"}, log_time_ns=0)
    return path


@pytest.fixture(scope="module")
def demo_log(tmp_path_factory):
    """Three noisy demonstrations on /demo1/pose .. /demo3/pose (not the default names)."""
    d = insertion_demos(3, n_raw=(300, 400, 350))
    return write_topics(tmp_path_factory.mktemp("anyone") / "mine.mcap",
                        {f"/demo{i + 1}/pose": rows for i, rows in enumerate(d)})


@pytest.mark.parametrize("topics, avoid, glob", [
    (["/demo1/pose", "/demo2/pose", "/demo3/pose"], [], "/demo*/pose"),
    (["/demos/alice/ee_pose", "/demos/bob/ee_pose"], [], "/demos/*/ee_pose"),
    (["/left/tool", "/right/tool"], ["/left/camera"], "/*t/tool"),
    (["/a/pose", "/b/c/pose"], [], "/*/pose"),
    (["/only/one"], [], "/only/one"),
    (["/demo1/pose", "/demo2/pose"], ["/demo3/pose"], None),      # no glob leaves demo3 out
])
def test_suggested_glob_matches_all_and_nothing_else(topics, avoid, glob):
    got = suggest_glob(topics, avoid)
    assert got == glob
    if got is not None:   # the reader's own matching (LogReader.topics)
        assert all(fnmatch.fnmatchcase(t, got) for t in topics)
        assert not any(fnmatch.fnmatchcase(t, got) for t in avoid)


def test_align_on_other_topic_names_suggests_the_glob_then_runs_with_it(cli, demo_log, tmp_path):
    out = tmp_path / "aligned.mcap"
    r = cli("align", demo_log, "-o", out)
    line = assert_clean_failure(r, str(demo_log), "found 0", "/demo1/pose, /demo2/pose, /demo3/pose",
                                "--topic '/demo*/pose'", out=out)
    assert line.count(". ") == 0      # one sentence
    # the suggestion works as given, and the success line says what align did
    r = cli("align", demo_log, "-o", out, "--topic", "/demo*/pose", "--n", "200")
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("align: 3 demonstrations, 200 points each, ")
    assert "key points" in lines[0] and "mm of their mean" in lines[0] and str(out) in lines[0]


def test_success_line_honours_quiet(capsys):
    from cbtools.lfd.commands import _align_summary

    figures = {"demos": 3, "n": 200, "reference": "d1", "key_points": 30, "key_points_capped": 0,
               "key_points_dropped": 0, "tolerance_mm": 2.0, "spread_mm": 31.5}
    _align_summary(figures, {"quiet": True, "output": "a.mcap"})
    assert capsys.readouterr().err == ""
    _align_summary(figures, {"quiet": False, "output": "a.mcap"})
    assert capsys.readouterr().err == ("align: 3 demonstrations, 200 points each, 30 key points (RDP within "
                                       "2 mm), reference d1; aligned demos within 31.5 mm of their mean "
                                       "-> a.mcap\n")


def test_no_posestamped_topic_at_all_lists_what_is_there(tmp_path):
    src = write_topics(tmp_path / "chat.mcap", {}, {"/chatter": "std_msgs/msg/String"})
    with pytest.raises(BadInput, match=r"no geometry_msgs/msg/PoseStamped topic at all, only "
                                       r"/chatter \(std_msgs/msg/String\)$"):
        load_demos([src], "/demos/*/ee_pose")


def test_many_topics_are_truncated(tmp_path):
    d = insertion_demos(1, n_raw=(50,))[0]
    src = write_topics(tmp_path / "many.mcap", {f"/robot/run{k:02d}/pose": d for k in range(10)})
    with pytest.raises(BadInput) as e:
        load_demos([src], "/demos/*/ee_pose")
    msg = str(e.value)
    assert "/robot/run05/pose and 4 more: select them with --topic '/robot/run0*/pose'" in msg
    assert "/robot/run06/pose" not in msg


def test_suggestion_spans_every_input(tmp_path):
    d = insertion_demos(2, n_raw=(60, 70))
    a = write_topics(tmp_path / "a.mcap", {"/arm_a/pose": d[0], "/arm_a/goal": d[0]})
    b = write_topics(tmp_path / "b.mcap", {"/arm_b/pose": d[1], "/arm_b/goal": d[1]})
    with pytest.raises(BadInput, match=r"the PoseStamped topics there are /arm_a/goal, /arm_a/pose, "
                                       r"/arm_b/goal, /arm_b/pose: select them with --topic '/arm_\*/\*'$"):
        load_demos([a, b], "/demos/*/ee_pose")


def test_gc_on_unaligned_demonstrations_says_run_align_first(cli, demo_log, tmp_path):
    std = tmp_path / "demos.mcap"
    write_demos_log(std, insertion_demos(2, n_raw=(80, 90)))
    out = tmp_path / "gc.mcap"
    line = assert_clean_failure(cli("gc", std, "-o", out), str(std), "unaligned demonstrations",
                                f"run `cbtools align {std} -o aligned.mcap` first", out=out)
    assert "--topic" not in line      # the default glob of align selects them
    with pytest.raises(BadInput, match=r"run `cbtools align \S+mine\.mcap --topic '/demo\*/pose' "
                                       r"-o aligned\.mcap` first"):
        load_demos([demo_log], "/aligned/*/ee_pose", "aligned demonstration", unaligned=True)
