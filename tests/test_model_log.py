"""Model logs: weights as an attachment, loaded safely; every way a model log can be wrong is
one sentence (issue 12)."""

import io
import json
import os
import pickle

import pytest
import torch

from cbtools import model_log as M
from cbtools.errors import BadInput
from cbtools.log import LogWriter
from cbtools.pose.lifting.net import LiftingNet

torch.set_num_threads(1)
ARCH = {"n_in": 8, "n_out": 12, "width": 16, "blocks": 1}


def _model_log(path, kind="pose3d", arch=ARCH, state=None, extra=None, raw=None, weights=True):
    """A model log: `state` (default: a fresh LiftingNet(**arch), returned) through write_model;
    or `raw` bytes as the weights attachment (`weights=False`: none) beside a written record."""
    net = None
    with LogWriter(path) as w:
        w.write("/train/loss", "std_msgs/msg/String", {"data": "1.0"}, log_time_ns=1)
        if raw is None and weights:
            if state is None:
                torch.manual_seed(0)
                net = LiftingNet(**arch)
                state = net.state_dict()
            M.write_model(w, kind, arch, state, extra)
        else:
            if raw is not None:
                w.attach(M.WEIGHTS_ATTACHMENT, raw, M.WEIGHTS_MEDIA_TYPE)
            w.metadata(M.MODEL_RECORD, {"kind": kind, "arch": json.dumps(arch), "extra": "{}"})
    return net


def test_round_trip_gives_the_same_network(tmp_path):
    net = _model_log(tmp_path / "m.mcap", extra={"normalization": {"mean": [0.0], "std": [1.0]}})
    m = M.read_model(tmp_path / "m.mcap", "pose3d", "infer-3d")
    assert m.kind == "pose3d" and m.arch == ARCH and m.extra["normalization"]["std"] == [1.0]
    x = torch.randn(5, 8)
    with torch.no_grad():
        assert torch.equal(net.eval()(x), m.build()(x))


def test_a_log_without_a_model_or_weights_is_bad_input(tmp_path):
    with LogWriter(tmp_path / "plain.mcap") as w:
        w.write("/x", "std_msgs/msg/String", {"data": "1.0"}, log_time_ns=1)
    needs = r"infer-3d needs a pose3d model \(the output of train-3d\)"
    with pytest.raises(BadInput, match=r"plain.mcap: not a model log .*" + needs):
        M.read_model(tmp_path / "plain.mcap", "pose3d", "infer-3d")
    _model_log(tmp_path / "empty.mcap", weights=False)
    with pytest.raises(BadInput, match=r"without weights \(no attachment 'weights.pt'\)"):
        M.read_model(tmp_path / "empty.mcap", "pose3d", "infer-3d")


def test_a_2d_model_given_where_a_3d_one_is_needed(tmp_path):
    _model_log(tmp_path / "m.mcap", kind="pose3d")
    with pytest.raises(BadInput, match=r"a pose3d model; infer-2d needs a pose2d model \(the output of train-2d\)"):
        M.read_model(tmp_path / "m.mcap", "pose2d", "infer-2d")
    assert M.read_model(tmp_path / "m.mcap", ("pose3d", "fusion"), "fuse").kind == "pose3d"


def test_weights_of_another_architecture_do_not_fit(tmp_path):
    other = LiftingNet(**{**ARCH, "width": 32}).state_dict()
    _model_log(tmp_path / "m.mcap", state=other)
    m = M.read_model(tmp_path / "m.mcap", "pose3d", "infer-3d")
    with pytest.raises(BadInput, match=r"does not fit a LiftingNet\(.*width=16.*\): tensors of another shape"):
        m.build()


@pytest.mark.parametrize("arch, match", [
    ({**ARCH, "width": 10**7}, r"arch.width' is 10000000; expected an integer from 1 to 8192"),
    ({**ARCH, "evil": 1}, r"has 'evil', which a LiftingNet does not take"),
    ({**ARCH, "blocks": True}, r"arch.blocks' is True"),
    ([1, 2], r"'arch' must be a JSON object"),
])
def test_the_architecture_a_log_asks_for_is_bounded(tmp_path, arch, match):
    _model_log(tmp_path / "m.mcap", arch=arch, raw=b"x")
    with pytest.raises(BadInput, match=match):
        M.read_model(tmp_path / "m.mcap", "pose3d", "infer-3d")


class _RunsCode:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_a_crafted_pickle_never_runs(tmp_path):
    marker = tmp_path / "pwned"
    buf = io.BytesIO()
    torch.save({"inp.0.weight": _RunsCode(marker)}, buf)
    for raw in (buf.getvalue(), pickle.dumps(_RunsCode(marker)), b"not a torch file"):
        _model_log(tmp_path / "m.mcap", raw=raw)
        with pytest.raises(BadInput, match=r"attachment 'weights.pt' is not a state_dict torch loads safely"):
            M.read_model(tmp_path / "m.mcap", "pose3d", "infer-3d")
        os.remove(tmp_path / "m.mcap")
    assert not marker.exists()
    buf = io.BytesIO()
    torch.save([torch.zeros(2)], buf)           # loads safely, but is no state_dict
    _model_log(tmp_path / "m.mcap", raw=buf.getvalue())
    with pytest.raises(BadInput, match=r"holds a list; expected a state_dict"):
        M.read_model(tmp_path / "m.mcap", "pose3d", "infer-3d")
