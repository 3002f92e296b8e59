"""What one `twin run` session produced, as arrays: the result of `runner.run_session`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class TwinRecording:
    """Everything a run produced, as arrays; times are monotonic ns."""

    names: tuple[str, ...]
    virtual_t: np.ndarray
    virtual_q: np.ndarray
    command_t: np.ndarray
    command_seq: np.ndarray
    command_q: np.ndarray
    command_sent: np.ndarray
    """bool: the transport accepted it (False: broker down, counted lost)."""
    physical_t: np.ndarray
    physical_q: np.ndarray
    state_seq: np.ndarray
    latency: dict[str, np.ndarray]
    """direction -> (K, 3) int64 rows of seq, sent_ns, received_ns."""
    pca_events: list
    faults: list[tuple[int, str]]
    stats: dict
    peer_meta: dict = field(default_factory=dict)
    command_index: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    """Plan waypoint index of each sent command."""
    command_pass: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    """Pass through the plan (0-based) of each sent command."""
    segments: list = field(default_factory=list)
    """(name, first index, end index) of the plan's trajectories."""
    measured_t: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    measured_q: np.ndarray = field(default_factory=lambda: np.zeros((0, 7)))
    """The simulated robot's own record, one sample per PLC cycle (empty for a real robot)."""
