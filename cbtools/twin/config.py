"""Typed parameters of the twin stages; the same names are the CLI flags and pipeline keys."""
from __future__ import annotations

import os
from dataclasses import dataclass

from cbtools.twin import constants as C

TRANSPORTS = ("mqtt", "ads")
PEERS = ("physical", "virtual", "none")


@dataclass(frozen=True)
class TwinRunConfig:
    transport: str = "mqtt"
    """mqtt | ads."""
    robot: str = "kr120"
    """kr120 (6 axes + E1 track) | kr5."""
    trajectory: str = "reach"
    """reach | x | y | z | triangle | cartesian | random, or the path of a log with a JointState topic."""
    trajectory_topic: str = ""
    """JointState topic to replay when --trajectory is a log (default: the only JointState topic)."""
    rate: float = 0.0
    """Command rate in Hz (0: 250 for MQTT, 1000 for ADS, the paper's rates)."""
    duration: float = 10.0
    """Seconds to run, repeating the trajectory; 0 runs it once."""
    broker: str = ""
    """mqtt://host:port of a real broker; '' starts the embedded one; 'env' reads CBTOOLS_MQTT_BROKER (embedded if unset)."""
    qos: int = 0
    """MQTT QoS, 0 or 1."""
    codec: str = "fixed"
    """MQTT frame codec: fixed (Fig 4.8 text, 0.001 deg) | lossless (binary float64)."""
    command_topic: str = ""
    """MQTT command topic (default cbtools/<robot>/command)."""
    state_topic: str = ""
    """MQTT state topic (default cbtools/<robot>/state)."""
    ads_net_id: str = ""
    """AMS net id of the PLC (default <ip>.1.1)."""
    ads_ip: str = ""
    """IP of a real PLC with --peer none; with a simulated peer, the loopback address to bind (default: first free)."""
    ads_port: int = C.ADS_PORT
    """AMS port of the PLC runtime."""
    ads_command_var: str = C.ADS_COMMAND_VAR
    """PLC variable (ST_TwinFrame) the bridge writes."""
    ads_state_var: str = C.ADS_STATE_VAR
    """PLC variable (ST_TwinFrame) the bridge polls."""
    peer: str = "physical"
    """physical: simulated robot process; virtual: a second virtual robot (VtoV); none: a real robot/PLC."""
    plc_cycle_s: float = 0.001
    """PLC task cycle of the simulated robot, seconds."""
    filter_tau_s: float = 0.02
    """First-order delay filter time constant, seconds."""
    state_rate: float = 0.0
    """Rate of state frames from the physical side in Hz (0: the command rate)."""
    pca_threshold: float = 0.1
    """Algorithm 5 threshold on A1..A6, rad."""
    pca_threshold_m: float = 0.05
    """Algorithm 5 threshold on E1, m."""
    silence_s: float = 0.25
    """No physical state for this long counts as silence (PCA holds), seconds."""
    n_goals: int = 10
    """Random goal poses for --trajectory random."""
    cartesian_speed: float = 0.25
    """End-effector speed of the Cartesian path experiments, m/s."""

    def __post_init__(self) -> None:
        if self.transport not in TRANSPORTS:
            raise ValueError(f"transport must be one of {', '.join(TRANSPORTS)}, got '{self.transport}'")
        if self.robot not in C.ROBOTS:
            raise ValueError(f"robot must be one of {', '.join(C.ROBOTS)}, got '{self.robot}'")
        if self.peer not in PEERS:
            raise ValueError(f"peer must be one of {', '.join(PEERS)}, got '{self.peer}'")
        if self.qos not in (0, 1):
            raise ValueError(f"qos must be 0 or 1, got {self.qos}")
        if self.codec not in ("fixed", "lossless"):
            raise ValueError(f"codec must be fixed or lossless, got '{self.codec}'")
        if self.rate < 0 or self.rate > 5000:
            raise ValueError(f"rate must be in (0, 5000] Hz (0 for the default), got {self.rate}")
        if self.duration < 0:
            raise ValueError(f"duration must be >= 0 s, got {self.duration}")
        if self.transport == "ads" and self.peer == "none" and not self.ads_ip:
            raise ValueError("ads_ip is required with --peer none (the address of the PLC)")
        for name in ("cartesian_speed", "plc_cycle_s", "pca_threshold", "pca_threshold_m", "silence_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")

    @property
    def effective_rate(self) -> float:
        return self.rate or (250.0 if self.transport == "mqtt" else 1000.0)

    @property
    def effective_state_rate(self) -> float:
        return self.state_rate or self.effective_rate

    def topics(self) -> tuple[str, str]:
        return (self.command_topic or C.command_topic(self.robot), self.state_topic or C.state_topic(self.robot))

    def broker_url(self) -> str:
        """'' for the embedded broker, else a mqtt:// URL."""
        if self.broker == "env":
            return os.environ.get(C.ENV_BROKER, "")
        return self.broker


@dataclass(frozen=True)
class TwinAnalyzeConfig:
    lag_compensation: bool = True
    """Remove the estimated lag before computing errors (--no-lag-compensation: raw)."""
    max_lag_s: float = 1.0
    """Largest lag searched, seconds."""

    def __post_init__(self) -> None:
        if not 0 < self.max_lag_s <= 10:
            raise ValueError(f"max_lag_s must be in (0, 10] s, got {self.max_lag_s}")
