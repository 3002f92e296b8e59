"""The CTRL reward (Eq 3.8-3.10; Liu et al. 2018): the observation compared with the demonstrations
translated into the scene's context.

Per frame j of the video (the tile after step j - 1 of the episode):

    R_feat(o_j) = -mean((En_s(o_j) - F_j)^2)                      (Eq 3.8)
    R_img(o_j)  = -mean((o_j - M_j)^2)                            (Eq 3.9)
    R(o_j)      = (R_feat + alpha R_img) * (j / (T - 1))^2         (Eq 3.10, on even j > 0)

F_j (z,) and M_j (3, H, W) are the mean over the demonstrations of the translated features
T(z_s, z_t) and translated images M(O_j^s, O_0^t) for the scene's context
(`cbtools.ctrl.translation.model.translated_context`), cached once per scene. Pixels in the network's
scale [-1, 1]. Means, not sums (the reference code sums): the scale of the reward then does
not depend on the image size or z. The reference code gives the cost on every second step,
weighted j^2; we weight (j / (T - 1))^2 (the same shape, bounded by 1). An identical
observation gives 0, the maximum.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cbtools.ctrl.policy.env import frame_weight


def reward_value(net, feat_j, img_j, obs_img: np.ndarray, alpha: float) -> float:
    """Eq 3.8 + alpha Eq 3.9 (unweighted) of one observed frame.

    net     : CtrlNet (eval mode: dropout off)
    feat_j  : (z,) translated features F_j (tensor or array)
    img_j   : (3, H, W) translated image M_j in [-1, 1] (tensor or array)
    obs_img : (H, W, 3) uint8 observed frame o_j
    """
    import torch

    from cbtools.ctrl.translation.model import to_tensor

    with torch.no_grad():
        x = to_tensor(obs_img[None])
        z = net.encode(x)[0]
        f = torch.as_tensor(np.asarray(feat_j), dtype=torch.float32) if not isinstance(feat_j, torch.Tensor) else feat_j
        m = torch.as_tensor(np.asarray(img_j), dtype=torch.float32) if not isinstance(img_j, torch.Tensor) else img_j
        r_feat = -torch.mean((z - f) ** 2)                 # Eq 3.8
        r_img = -torch.mean((x[0] - m) ** 2)               # Eq 3.9
        return float(r_feat + alpha * r_img)


class TranslatedReward:
    """reward(scene_index, j, tile_pose) -> Eq 3.10 for TileEnv.

    net      : CtrlNet (put in eval mode here)
    contexts : per scene (feats (T, z), images (T, 3, H, W)) from `translated_context`
    renderer : cbtools.ctrl.videos.render.Renderer at the network's size
    targets  : per scene the target cell (ix, iy) the renderer draws
    view     : the camera the reward sees ('iso')
    The last rendered frame is kept, so the frozen frames after a contact render once.
    """

    def __init__(self, net, contexts: Sequence, renderer, targets: Sequence, view: str = "iso",
                 alpha: float = 1.0):
        import torch

        if len(contexts) != len(targets):
            raise ValueError(f"{len(contexts)} translated contexts for {len(targets)} scenes")
        self.net = net.eval()
        self.contexts = [(torch.as_tensor(np.asarray(f), dtype=torch.float32),
                          torch.as_tensor(np.asarray(m), dtype=torch.float32)) for f, m in contexts]
        self.frames = len(self.contexts[0][0]) if self.contexts else 0
        self.renderer = renderer
        self.targets = [tuple(int(v) for v in t) for t in targets]
        self.view = view
        self.alpha = float(alpha)
        self._last: tuple[int, bytes, np.ndarray] | None = None
        self.renders = 0
        """Frames rendered so far (a benchmark figure)."""

    def observe(self, scene_index: int, pose: np.ndarray) -> np.ndarray:
        """The reward camera's frame (H, W, 3) uint8 of the tile at `pose` (7,) in the scene."""
        key = np.asarray(pose, float).tobytes()
        if self._last is not None and self._last[0] == scene_index and self._last[1] == key:
            return self._last[2]
        img = self.renderer.render(np.asarray(pose, float), target=self.targets[scene_index], view=self.view)
        self.renders += 1
        self._last = (scene_index, key, img)
        return img

    def __call__(self, scene_index: int, j: int, pose: np.ndarray) -> float:
        w = frame_weight(j, self.frames)
        if w == 0.0:
            return 0.0
        feats, images = self.contexts[scene_index]
        return w * reward_value(self.net, feats[j], images[j], self.observe(scene_index, pose), self.alpha)
