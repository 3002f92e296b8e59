"""cbtools translate: the demonstrations translated into each target scene's context, and the
translation success of Table 3.3 (§3.6.2).

For every target scene (make-scenes) and every view that the model was trained on, the scene
shows and the videos hold, every demonstration video is translated into the scene's context
(its first frame) with the context translation model: M(O_t^d, O_0^scene) for each frame t.
The mean over the demonstrations (Eq 3.9's mean of the translated images; the reward's target)
and the first ``--singly`` demonstrations one by one are written as frames. The tile's final
position is read back from the last translated frame (`cbtools.ctrl.videos.render.read_tile`:
colour segmentation of the tile's red, back-projected onto the plane of a tile resting on the
grid); the translation succeeds when its non-overlap with the target cell's tile square is at
most ``--threshold-cm2`` (§3.6.2: 30 cm^2 = 0.5 cm x 60 cm). Table 3.3's text is the one
lfd-experiment prints (`cbtools.lfd.experiment.tables.format_table3`).

Translation clock (log times): scene k (in the scenes log's order) occupies [k s, (k + 1) s);
its frame j of T at k s + j x (1 s / T); its TranslationResult messages at k s + (T - 1)/T s,
with the last frame they were read from.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cbtools.ctrl import names as N
from cbtools.errors import BadInput
from cbtools.lfd import names as LN
from cbtools.lfd.experiment.tables import MEAN, format_table3, table3_counts

SCENE_NS = 1_000_000_000
"""Log-time span of one scene on the translation clock, ns."""
TABLE_TOPIC = "/translation/table"
STRING_TYPE = "std_msgs/msg/String"


@dataclass
class Translation:
    """One demonstration set translated into one scene from one view (a TranslationResult)."""

    scene: str
    view: str
    source: str
    success: bool
    non_overlap_cm2: float
    threshold_cm2: float
    tile: np.ndarray
    """(3,) m world: the read-back tile centre (x, y on the read plane; NaN where none)."""
    target_cell: tuple[int, int]
    phase: int

    def to_msg(self, t_ns: int) -> dict:
        x, y, z = (float(v) for v in self.tile)
        return {"header": {"stamp": {"sec": t_ns // SCENE_NS, "nanosec": t_ns % SCENE_NS},
                           "frame_id": "world"},
                "scene": self.scene, "view": self.view, "source": self.source,
                "success": bool(self.success), "non_overlap_cm2": float(self.non_overlap_cm2),
                "threshold_cm2": float(self.threshold_cm2), "tile": {"x": x, "y": y, "z": z},
                "target_cell": [int(self.target_cell[0]), int(self.target_cell[1])],
                "phase": int(self.phase)}


# ----------------------------------------------------------------------------- the stage's work

def _demo_name(video) -> str:
    return str(video.name)


@dataclass
class Job:
    """What `translate` needs, read and checked before any output is opened."""

    net: Any
    """The CtrlNet (eval mode)."""
    size: int
    views: tuple[str, ...]
    """The views translated: trained on, held by the videos and shown by some scene."""
    scenes: list
    """[(Scene, {view: first frame (H, W, 3) uint8})]"""
    videos: list
    frames: int


def load(model, videos_path: Path, scenes_path: Path) -> Job:
    """Read and check the inputs (BadInput, one sentence): ``model`` a
    `cbtools.model_log.ModelLog` of kind ctrl; the scenes and videos of the model's image
    size and views; at least one scene and one video."""
    from cbtools.ctrl.videos.logio import read_scenes, read_videos

    mpath = model.path
    size = int(model.arch.get("size", model.extra.get("size", 0)))
    views = model.extra.get("views")
    if not isinstance(views, (list, tuple)) or not all(isinstance(v, str) for v in views):
        raise BadInput(f"{mpath}: record 'cbtools.model' field 'extra' lacks the list of views the "
                       "model was trained on; expected the output of train-ctrl")
    trained = tuple(views)
    scenes = read_scenes(scenes_path)
    if not scenes:
        raise BadInput(f"{scenes_path}: no scenes (no {N.SCENE_INFO_TOPIC.format(scene='<k>')} "
                       f"messages); expected the output of make-scenes")
    videos = read_videos(videos_path)
    if not videos:
        raise BadInput(f"{videos_path}: no demonstration videos (no "
                       f"{N.VIDEO_INFO_TOPIC.format(demo='<demo>')} messages); expected the output "
                       "of render-demos")
    # -- checks before anything is written
    for scene, images in scenes:
        for view, img in images.items():
            if img.shape[0] != size or img.shape[1] != size:
                raise BadInput(f"{scenes_path}: scene {scene.name!r} images are {img.shape[0]} px; "
                               f"the model {mpath} was trained on {size} px")
            if view not in trained:
                raise BadInput(f"{scenes_path}: scene {scene.name!r} has view {view!r}, which the model "
                               f"{mpath} was not trained on (it knows {', '.join(trained)})")
    video_views: set[str] = set()
    lengths = set()
    for v in videos:
        for view, frames in v.frames.items():
            if frames.shape[1] != size or frames.shape[2] != size:
                raise BadInput(f"{videos_path}: video {v.name!r} frames are {frames.shape[1]} px; "
                               f"the model {mpath} was trained on {size} px")
            video_views.add(view)
            lengths.add(frames.shape[0])
    if len(lengths) > 1:
        raise BadInput(f"{videos_path}: videos of different lengths ({', '.join(map(str, sorted(lengths)))} "
                       "frames); expected the frames of one render-demos run")
    usable = [v for v in trained if v in video_views and any(v in im for _, im in scenes)]
    if not usable:
        raise BadInput(f"{scenes_path}: no view is shown by the scenes, held by the videos of "
                       f"{videos_path} and known to the model {mpath} ({', '.join(trained)})")

    return Job(model.build(), size, tuple(usable), scenes, videos, lengths.pop())


def translate(job: Job, writer, cfg, progress: Callable[..., Iterable] | None = None) -> dict:
    """Translate the job's videos into every scene (cfg: a TranslateConfig); write the frames,
    the TranslationResult messages and the Table 3.3 text (``writer``: a LogWriter). Returns
    {figures, table, results}; prints nothing (the stage prints the table)."""
    import torch

    from cbtools.ctrl.translation.model import encode_sources, to_uint8, translate_encoded
    from cbtools.ctrl.videos.render import non_overlap_cm2, read_tile, scene_cell
    from cbtools.pose.messages import header

    scenes, videos, usable, size = job.scenes, job.videos, job.views, job.size
    net = job.net
    torch.set_num_threads(1)
    T = job.frames
    frame_ns = SCENE_NS // T
    results: list[Translation] = []
    encoded = {}       # En_s of every demonstration frame, per view: the same for every scene
    for view in usable:
        demos = [v for v in videos if view in v.frames]
        encoded[view] = (demos, encode_sources(net, np.stack([v.frames[view] for v in demos])))
    items = list(enumerate(scenes))
    if progress is not None:
        items = progress(items, total=len(items), description="translate")
    for k, (scene, images) in items:
        base = k * SCENE_NS
        spec = scene_cell(tuple(scene.target), scene.cell)
        centre = spec.target_center()
        for view in usable:
            if view not in images:
                continue
            demos, z_s = encoded[view]
            _, each = translate_encoded(net, z_s, images[view])          # (D, T, 3, H, W)
            sources = [(MEAN, each.mean(0))] + [(_demo_name(v), each[d])
                                                for d, v in enumerate(demos[:cfg.singly])]
            for source, imgs in sources:
                out = to_uint8(imgs)
                topic = N.TRANSLATED_TOPIC.format(scene=scene.name, view=view, source=source)
                for j, img in enumerate(out):
                    t = base + j * frame_ns
                    writer.write(topic, N.IMAGE_TYPE, {
                        "header": header(t, f"{view}_camera_optical"), "height": size, "width": size,
                        "encoding": "rgb8", "step": 3 * size,
                        "data": np.ascontiguousarray(img).reshape(-1)}, log_time_ns=t)
                xy, found = read_tile(out[-1], tuple(scene.target), view, size, scene.cell)
                if found:
                    d = xy - centre[:2]
                    no = non_overlap_cm2(float(d[0]), float(d[1]))
                    tile = np.array([xy[0], xy[1], centre[2]])
                else:
                    no, tile = float("nan"), np.full(3, np.nan)
                r = Translation(scene=str(scene.name), view=view, source=source,
                                success=bool(found and no <= cfg.threshold_cm2), non_overlap_cm2=no,
                                threshold_cm2=float(cfg.threshold_cm2), tile=tile,
                                target_cell=(int(scene.target[0]), int(scene.target[1])),
                                phase=int(scene.phase))
                results.append(r)
                t = base + (T - 1) * frame_ns
                writer.write(LN.TRANSLATION_TOPIC, LN.TRANSLATION_TYPE, r.to_msg(t), log_time_ns=t)
    table = format_table3(results, cfg.threshold_cm2)
    writer.write(TABLE_TOPIC, STRING_TYPE, {"data": table}, log_time_ns=len(scenes) * SCENE_NS)
    counts = table3_counts(results)
    cells = table3_counts(results, cell_level=True)
    figures: dict[str, Any] = {"scenes": len(scenes), "demos": len(videos), "views": ",".join(usable)}
    for key in ("iso", "bottom", "overall"):
        s, f = counts[key]
        if s + f:
            figures[f"success_{key}_%"] = round(100.0 * s / (s + f), 1)
            cs, cf = cells[key]
            figures[f"cell_{key}_%"] = round(100.0 * cs / (cs + cf), 1)
    return {"figures": figures, "table": table, "results": results}
