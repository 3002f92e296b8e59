"""Model logs: a trained network (pose, CTRL) as an MCAP log (issues 12, 13).

A model log is an ordinary cbtools log (its training metrics are time series in it) that also
holds the network:

* attachment ``weights.pt``: ``torch.save`` of the network's ``state_dict``, read back only
  with ``torch.load(weights_only=True)`` (tensors and plain containers; a pickle that would
  build any other object is refused, so a crafted model log cannot run code);
* metadata record ``cbtools.model``: ``kind`` (``pose2d`` for a `hourglass.net.StackedHourglass`,
  ``pose3d`` / ``fusion`` for a `lifting.net.LiftingNet`), ``arch`` (the constructor's keyword
  arguments, JSON) and ``extra`` (JSON: the training split's normalisation, keypoint names,
  crop and heatmap sizes: whatever inference needs to reproduce the training inputs).

Reading checks, each failure one sentence (BadInput, exit 2): the record is there, the kind is
the one the caller needs, the architecture has only known, bounded arguments (a log cannot make
us allocate a network of any size), the weights attachment is there, loads safely, and fits the
architecture exactly (no missing, unexpected or reshaped tensor).
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path

from cbtools.errors import BadInput

WEIGHTS_ATTACHMENT = "weights.pt"
WEIGHTS_MEDIA_TYPE = "application/x-pytorch"
MODEL_RECORD = "cbtools.model"
KINDS = {"pose2d": "StackedHourglass", "pose3d": "LiftingNet", "fusion": "LiftingNet",
         "ctrl": "CtrlNet", "ctrl_policy": "PolicyNet"}
"""Model kind -> the class it builds, found in the module of MODULES (imported only to load)."""
MODULES = {"pose2d": "cbtools.pose.hourglass.net", "pose3d": "cbtools.pose.lifting.net",
           "fusion": "cbtools.pose.lifting.net",
           "ctrl": "cbtools.ctrl.translation.model", "ctrl_policy": "cbtools.ctrl.policy.policy"}
MADE_BY = {"pose2d": "train-2d", "pose3d": "train-3d", "fusion": "train-fusion", "ctrl": "train-ctrl",
           "ctrl_policy": "train-policy"}
ARCH_LIMITS = {
    "StackedHourglass": {"n_stacks": (1, 16), "width": (2, 1024), "n_joints": (1, 64), "increase": (0, 1024),
                         "depth": (1, 6), "in_channels": (1, 4)},
    "LiftingNet": {"n_in": (1, 1024), "n_out": (1, 1024), "width": (1, 8192), "blocks": (1, 8),
                   "dropout": (0.0, 0.99), "n_imu": (0, 1024)},
    "CtrlNet": {"size": (16, 256), "z": (1, 4096), "dropout": (0.0, 0.99), "batch_norm": (0, 1)},
    "PolicyNet": {"n_obs": (1, 4096), "n_act": (1, 64), "width": (1, 4096), "layers": (1, 8), "heads": (1, 5000),
                  "ctx_size": (0, 256), "ctx_z": (0, 4096), "ctx_batch_norm": (0, 1)},
}
"""The constructor arguments a model log may set, and their ranges (far above both presets)."""


@dataclass
class ModelLog:
    """A model read from a model log: what to build and the weights to load into it."""

    path: Path
    kind: str
    arch: dict
    state_dict: dict
    extra: dict = field(default_factory=dict)

    def build(self):
        """The network with the weights loaded (eval mode). BadInput if they do not fit."""
        import importlib

        module = importlib.import_module(MODULES[self.kind])
        net = getattr(module, KINDS[self.kind])(**self.arch)
        own = net.state_dict()
        missing = sorted(set(own) - set(self.state_dict))
        unexpected = sorted(set(self.state_dict) - set(own))
        reshaped = sorted(k for k in set(own) & set(self.state_dict)
                          if tuple(own[k].shape) != tuple(self.state_dict[k].shape))
        if missing or unexpected or reshaped:
            parts = [f"{what} {', '.join(keys[:3])}{' ...' if len(keys) > 3 else ''}"
                     for what, keys in (("missing", missing), ("unexpected", unexpected),
                                        ("of another shape:", reshaped)) if keys]
            raise BadInput(f"{self.path}: attachment '{WEIGHTS_ATTACHMENT}' does not fit a "
                           f"{KINDS[self.kind]}({_args(self.arch)}): tensors {'; '.join(parts)}")
        net.load_state_dict(self.state_dict, strict=True)
        return net.eval()


def _args(arch: dict) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in sorted(arch.items()))


def write_model(writer, kind: str, arch: dict, state_dict: dict, extra: dict | None = None) -> None:
    """Store a network in the log being written (a `cbtools.log.LogWriter`)."""
    import torch

    if kind not in KINDS:
        raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    check_arch(kind, arch, "write_model")
    buf = io.BytesIO()
    torch.save({k: v.detach().cpu() for k, v in state_dict.items()}, buf)
    writer.attach(WEIGHTS_ATTACHMENT, buf.getvalue(), WEIGHTS_MEDIA_TYPE)
    writer.metadata(MODEL_RECORD, {"kind": kind, "arch": json.dumps(arch, sort_keys=True),
                                   "extra": json.dumps(extra or {}, sort_keys=True)})


def check_arch(kind: str, arch, where) -> dict:
    """`arch` if it holds only known constructor arguments of `kind`'s network within
    ARCH_LIMITS; BadInput naming `where` otherwise."""
    limits = ARCH_LIMITS[KINDS[kind]]
    if not isinstance(arch, dict):
        raise BadInput(f"{where}: record '{MODEL_RECORD}' field 'arch' must be a JSON object, "
                       f"got {type(arch).__name__}")
    for key, value in arch.items():
        if key not in limits:
            raise BadInput(f"{where}: record '{MODEL_RECORD}' field 'arch' has {key!r}, which a "
                           f"{KINDS[kind]} does not take; expected some of {', '.join(limits)}")
        lo, hi = limits[key]
        integer = isinstance(lo, int)
        ok = (isinstance(value, int) if integer else isinstance(value, (int, float))) and not isinstance(value, bool)
        if not ok or not lo <= value <= hi:
            raise BadInput(f"{where}: record '{MODEL_RECORD}' field 'arch.{key}' is {value!r}; expected "
                           f"{'an integer' if integer else 'a number'} from {lo} to {hi}")
    return arch


def read_model(path: str | Path, kind: str | tuple[str, ...], needed_by: str) -> ModelLog:
    """The model in the log at `path`; `kind` is the kind (or kinds) `needed_by` (a command
    name, for the messages) can use."""
    import pickle

    import torch

    from cbtools.log import LogReader

    path = Path(path)
    kinds = (kind,) if isinstance(kind, str) else tuple(kind)
    want = " or ".join(f"a {k} model (the output of {MADE_BY[k]})" for k in kinds)
    with LogReader(path) as r:
        rec = r.metadata().get(MODEL_RECORD)
        if rec is None:
            raise BadInput(f"{path}: not a model log (no '{MODEL_RECORD}' record); {needed_by} needs {want}")
        got = rec.get("kind", "")
        if got not in kinds:
            raise BadInput(f"{path}: a {got or 'unnamed'} model; {needed_by} needs {want}")
        try:
            arch, extra = json.loads(rec.get("arch", "")), json.loads(rec.get("extra", "{}"))
        except (ValueError, RecursionError) as e:
            raise BadInput(f"{path}: record '{MODEL_RECORD}' is not valid JSON ({e})") from None
        check_arch(got, arch, path)
        if not isinstance(extra, dict):
            raise BadInput(f"{path}: record '{MODEL_RECORD}' field 'extra' must be a JSON object")
        have = {a.name: a for a in r.attachments()}
        if WEIGHTS_ATTACHMENT not in have:
            raise BadInput(f"{path}: a {got} model log without weights (no attachment "
                           f"'{WEIGHTS_ATTACHMENT}'); it has: {', '.join(have) or 'no attachments'}")
        data = have[WEIGHTS_ATTACHMENT].data
    try:
        state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, ValueError, TypeError, AttributeError,
            KeyError, IndexError, OSError) as e:
        reason = str(e).splitlines()[0][:160] if str(e) else type(e).__name__
        raise BadInput(f"{path}: attachment '{WEIGHTS_ATTACHMENT}' is not a state_dict torch loads "
                       f"safely (weights_only): {reason}") from None
    if not isinstance(state, dict) or not all(isinstance(k, str) and isinstance(v, torch.Tensor)
                                              for k, v in state.items()):
        raise BadInput(f"{path}: attachment '{WEIGHTS_ATTACHMENT}' holds a {type(state).__name__}; "
                       "expected a state_dict (names -> tensors)")
    return ModelLog(path, got, arch, state, extra)
