"""The network of §2.4.2: the lifting network (3D, Fig 2.6) with its DNN-fusion variant
(§2.4.3, Fig 2.8, Eq 2.2).

LiftingNet (Martinez et al.'s baseline): Linear(n_in, width) + BN + ReLU + dropout; ``blocks``
residual blocks of two [Linear + BN + ReLU + dropout] each, added to their input; a final
Linear(width, n_out). The fusion variant adds the IMU pose through Linear(n_imu, width) +
ReLU to the sum of the last residual connection, per sample only where ``imu_mask`` is true.
"""

from __future__ import annotations

import torch
from torch import nn


def _linear_block(c_in: int, c_out: int, dropout: float) -> nn.Sequential:
    return nn.Sequential(nn.Linear(c_in, c_out), nn.BatchNorm1d(c_out), nn.ReLU(inplace=True),
                         nn.Dropout(dropout))


class LiftingNet(nn.Module):
    """§2.4.2's 2D -> 3D network, and with ``n_imu > 0`` the DNN fusion of Fig 2.8.

    forward(x (N, n_in), imu (N, n_imu) or None, imu_mask (N,) bool or None) -> (N, n_out).
    Samples whose mask is false, or all when imu is None, skip the IMU branch: their output
    does not depend on their imu row (NaN allowed there) and they send no gradient to the
    branch (Eq 2.2: "the loss function will ignore X_sensor").
    """

    def __init__(self, n_in: int, n_out: int, width: int = 1024, blocks: int = 2,
                 dropout: float = 0.5, n_imu: int = 0):
        super().__init__()
        if n_in < 1 or n_out < 1 or width < 1 or blocks < 1 or not 0.0 <= dropout < 1.0 or n_imu < 0:
            raise ValueError(f"need n_in, n_out, width, blocks >= 1, 0 <= dropout < 1, n_imu >= 0; "
                             f"got {n_in}, {n_out}, {width}, {blocks}, {dropout}, {n_imu}")
        self.n_in, self.n_out, self.n_imu = n_in, n_out, n_imu
        self.inp = _linear_block(n_in, width, dropout)
        self.blocks = nn.ModuleList(
            nn.Sequential(_linear_block(width, width, dropout), _linear_block(width, width, dropout))
            for _ in range(blocks))
        # no batch norm in the branch: masked samples would enter its statistics
        self.imu_branch = (nn.Sequential(nn.Linear(n_imu, width), nn.ReLU(inplace=True))
                           if n_imu else None)
        self.out = nn.Linear(width, n_out)

    def forward(self, x: torch.Tensor, imu: torch.Tensor | None = None,
                imu_mask: torch.Tensor | None = None) -> torch.Tensor:
        h = self.inp(x)
        last = len(self.blocks) - 1
        for i, block in enumerate(self.blocks):
            r = block(h)
            if i == last and self.imu_branch is not None and imu is not None:
                mask = (torch.ones(len(x), dtype=torch.bool, device=x.device) if imu_mask is None
                        else imu_mask.to(torch.bool).reshape(-1))
                # zeros in place of masked rows, so NaN there cannot leak through 0 * NaN
                safe = torch.where(mask[:, None], imu, torch.zeros_like(imu))
                r = r + self.imu_branch(safe) * mask[:, None].to(r.dtype)
            h = h + r
        return self.out(h)
