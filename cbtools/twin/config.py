"""Typed parameters of the twin stages; the same names are the CLI flags and pipeline keys.

Secrets: a password in ``broker`` (mqtt://user:secret@host) is taken out in ``__post_init__``
and kept off the dataclass fields, so the field (and with it ``repr``, the provenance record
and the pipeline cache key, which all read the fields) holds ``mqtt://user:***@host``. A
``password_file`` is stored as its path, never its content; ``$CBTOOLS_MQTT_PASSWORD`` is read
when the run connects. ``MqttEndpoint`` is the resolved connection, and never prints the
password either.
"""
from __future__ import annotations

import math
import os
import ssl
from dataclasses import dataclass, field
from pathlib import Path

from cbtools.errors import BadInput
from cbtools.params import param
from cbtools.twin import constants as C
from cbtools.twin.transport import REDACTED, BrokerUrl, parse_broker_url, redact_url

TRANSPORTS = ("mqtt", "ads")
PEERS = ("physical", "virtual", "none")
_TLS_FIELDS = ("ca_file", "cert_file", "key_file")


def _number(cfg, name: str) -> float:
    v = getattr(cfg, name)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{name} must be a number, got {v!r}")
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number, got {v}")
    return float(v)


def _integer(cfg, name: str, lo: int, hi: int) -> int:
    v = getattr(cfg, name)
    if isinstance(v, bool) or not isinstance(v, int):
        raise ValueError(f"{name} must be an integer, got {v!r}")
    if not lo <= v <= hi:
        raise ValueError(f"{name} must be in {lo}..{hi}, got {v}")
    return v


def read_password_file(path: str) -> str:
    """The password in a file: its first line, without the line break. BadInput names the file."""
    p = Path(path).expanduser()
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise BadInput(f"password_file '{path}' does not exist") from None
    except IsADirectoryError:
        raise BadInput(f"password_file '{path}' is a directory, expected a file holding the password") from None
    except PermissionError:
        raise BadInput(f"password_file '{path}' is not readable") from None
    except (OSError, UnicodeDecodeError) as e:
        raise BadInput(f"password_file '{path}' cannot be read as UTF-8 text ({type(e).__name__})") from None
    line = text.splitlines()[0] if text else ""
    if not line:
        raise BadInput(f"password_file '{path}' is empty; expected the password on its first line")
    return line


def _check_file(name: str, path: str) -> None:
    p = Path(path).expanduser()
    if not p.exists():
        raise BadInput(f"{name} '{path}' does not exist")
    if not p.is_file():
        raise BadInput(f"{name} '{path}' is not a file")
    if not os.access(p, os.R_OK):
        raise BadInput(f"{name} '{path}' is not readable")


def _no_passphrase():
    raise BadInput("key_file is encrypted; give an unencrypted PEM key (openssl pkey -in KEY -out PLAIN)")


@dataclass(frozen=True)
class MqttEndpoint:
    """A real broker, resolved: where, who, and how (TLS). str() is scheme://host:port."""

    url: BrokerUrl
    username: str = ""
    password: str = field(default="", repr=False)
    ca_file: str = ""
    cert_file: str = ""
    key_file: str = ""

    def __str__(self) -> str:
        return str(self.url)

    @property
    def who(self) -> str:
        """' as user NAME' or '' (for error messages; never the password)."""
        return f" as user '{self.username}'" if self.username else ""

    def ssl_context(self) -> ssl.SSLContext | None:
        """None for mqtt://; for mqtts:// a client context that verifies the broker's certificate
        and host name (against ca_file, else the system's CAs) and presents cert_file/key_file."""
        if not self.url.tls:
            return None
        ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)           # CERT_REQUIRED, check_hostname
        if self.ca_file:
            try:
                ctx.load_verify_locations(cafile=str(Path(self.ca_file).expanduser()))
            except (ssl.SSLError, OSError) as e:
                raise BadInput(f"ca_file '{self.ca_file}' is not a PEM CA certificate "
                               f"({getattr(e, 'reason', None) or e})") from None
        else:
            ctx.load_default_certs()
        if self.cert_file:
            try:
                ctx.load_cert_chain(str(Path(self.cert_file).expanduser()),
                                    str(Path(self.key_file).expanduser()) if self.key_file else None,
                                    password=_no_passphrase)
            except (ssl.SSLError, OSError) as e:
                files = f"cert_file '{self.cert_file}'" + (f" / key_file '{self.key_file}'" if self.key_file else "")
                raise BadInput(f"{files}: not a PEM client certificate and its matching key "
                               f"({getattr(e, 'reason', None) or e})") from None
        return ctx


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
    """Command rate in Hz, 1..5000 (0: the seed's rates: 100 for the reach trajectory, the MATLAB
    planner's limit; else 250 for MQTT, 1000 for ADS)."""
    duration: float = 10.0
    """Seconds to run, repeating the trajectory; 0 runs it once (not used with --repeat).
    rate x duration: 1..1,000,000 commands."""
    broker: str = ""
    """mqtt://[user@]host[:port] or mqtts://... (TLS) of a real broker; '' starts the embedded one;
    'env' reads CBTOOLS_MQTT_BROKER (embedded if unset). A password in it is stored as ***."""
    username: str = ""
    """MQTT user name (default: the broker URL's, else $CBTOOLS_MQTT_USERNAME)."""
    password_file: str = ""
    """File whose first line is the MQTT password (default: the broker URL's, else
    $CBTOOLS_MQTT_PASSWORD). Only the path is stored."""
    ca_file: str = ""
    """mqtts: PEM CA certificate(s) the broker's certificate must chain to (default: the system's CAs)."""
    cert_file: str = ""
    """mqtts: PEM client certificate (for brokers that require one)."""
    key_file: str = ""
    """mqtts: PEM key of cert_file, unencrypted (default: in cert_file)."""
    qos: int = 0
    """MQTT QoS, 0 or 1."""
    codec: str = "fixed"
    """MQTT frame codec: fixed (Fig 4.8 text, see --joint-resolution) | lossless (binary float64)."""
    joint_resolution: str = param(
        "0.001rad", choices=C.JOINT_RESOLUTIONS,
        help="Fig 4.8 frame (--codec fixed): 0.001rad: joints in rad with three decimals, E1 in m with four "
             "(the seed's reading: 'the number under 0.001 radians is insignificant'); 0.001deg: KUKA "
             "degrees with three decimals, E1 in mm with four.")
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
    """PLC task cycle of the simulated robot, seconds (0.0001..1)."""
    filter_tau_s: float = 0.02
    """First-order delay filter time constant, seconds (>= 0)."""
    state_rate: float = 0.0
    """Rate of state frames from the physical side in Hz, 1..1/plc_cycle_s (0: the command rate)."""
    pca_threshold: float = 0.1
    """Algorithm 5 threshold on A1..A6, rad."""
    pca_threshold_m: float = 0.05
    """Algorithm 5 threshold on E1, m."""
    silence_s: float = 0.25
    """No physical state for this long counts as silence (PCA holds), seconds."""
    n_goals: int = 10
    """Random goal poses for --trajectory random (1..100)."""
    cartesian_speed: float = 0.25
    """End-effector speed of the Cartesian path experiments, m/s (0.01..2)."""
    repeat: int = param(0, min=0, max=C.MAX_REPEAT,
                        help="Play the trajectory this many times, each pass a run of Table 4.1 "
                             "(0: repeat for --duration; with repeat > 0 --duration is not used).")
    pca: bool = param(True, help="Algorithm 5 gates the playback (--no-pca: play the plan whatever the "
                                 "physical robot does; the comparison run of the fault injection).")
    fault: str = param("none", choices=("none", "drop"),
                       help="Fault injected into the simulated physical robot: drop: it loses every command "
                            "frame for --fault-duration-s from --fault-start-s after its first command.")
    fault_start_s: float = param(3.0, min=0, help="Start of the injected fault after the first command, s.")
    fault_duration_s: float = param(1.5, min=0, max=3600, help="Length of the injected fault, s.")

    def __post_init__(self) -> None:
        if self.transport not in TRANSPORTS:
            raise ValueError(f"transport must be one of {', '.join(TRANSPORTS)}, got '{self.transport}'")
        if self.robot not in C.ROBOTS:
            raise ValueError(f"robot must be one of {', '.join(C.ROBOTS)}, got '{self.robot}'")
        if self.peer not in PEERS:
            raise ValueError(f"peer must be one of {', '.join(PEERS)}, got '{self.peer}'")
        if self.qos not in (0, 1) or isinstance(self.qos, bool):
            raise ValueError(f"qos must be 0 or 1, got {self.qos!r}")
        if self.codec not in ("fixed", "lossless"):
            raise ValueError(f"codec must be fixed or lossless, got '{self.codec}'")
        self._check_numbers()
        if self.fault != "none" and self.peer != "physical":
            raise ValueError(f"fault '{self.fault}' is injected into the simulated physical robot; "
                             f"it needs --peer physical, got '{self.peer}'")
        if self.transport == "ads" and self.peer == "none" and not self.ads_ip:
            raise ValueError("ads_ip is required with --peer none (the address of the PLC)")
        self._check_broker()

    # -- numbers: finite, in range, and a bounded amount of work ---------------------------
    def _check_numbers(self) -> None:
        rate = _number(self, "rate")
        if rate != 0 and not C.MIN_RATE_HZ <= rate <= C.MAX_RATE_HZ:
            raise ValueError(f"rate must be in [{C.MIN_RATE_HZ:g}, {C.MAX_RATE_HZ:g}] Hz (0 for the default), "
                             f"got {self.rate}")
        duration = _number(self, "duration")
        if duration < 0:
            raise ValueError(f"duration must be >= 0 s (0 runs the trajectory once), got {self.duration}")
        if duration > 0 and not self.repeat:
            ticks = round(duration * self.effective_rate)
            if ticks < 1:
                raise ValueError(f"duration {self.duration:g} s at rate {self.effective_rate:g} Hz sends no command; "
                                 f"rate x duration must be at least 1")
            if ticks > C.MAX_TICKS:
                raise ValueError(f"duration {self.duration:g} s at rate {self.effective_rate:g} Hz is {ticks} "
                                 f"commands; one run sends at most {C.MAX_TICKS:,}")
        cycle = _number(self, "plc_cycle_s")
        if not 1e-4 <= cycle <= 1.0:
            raise ValueError(f"plc_cycle_s must be in [0.0001, 1] s, got {self.plc_cycle_s}")
        if _number(self, "filter_tau_s") < 0:
            raise ValueError(f"filter_tau_s must be >= 0 s (0: no filter), got {self.filter_tau_s}")
        state_rate = _number(self, "state_rate")
        if state_rate != 0 and not 1.0 <= state_rate <= 1.0 / cycle + 1e-9:
            raise ValueError(f"state_rate must be in [1, {1.0 / cycle:g}] Hz (at most one state per PLC cycle "
                             f"of {cycle:g} s; 0 for the command rate), got {self.state_rate}")
        for name in ("pca_threshold", "pca_threshold_m", "silence_s"):
            if not _number(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        speed = _number(self, "cartesian_speed")
        if not 0.01 <= speed <= 2.0:
            raise ValueError(f"cartesian_speed must be in [0.01, 2] m/s, got {self.cartesian_speed}")
        _integer(self, "n_goals", 1, C.MAX_N_GOALS)
        _integer(self, "ads_port", 1, 65535)

    # -- the broker and its credentials --------------------------------------------------
    def _check_broker(self) -> None:
        for name in ("broker", "username", "password_file", *_TLS_FIELDS):
            if not isinstance(getattr(self, name), str):
                raise ValueError(f"{name} must be a string, got {type(getattr(self, name)).__name__}")
        secret = ""
        if self.broker not in ("", "env"):
            url = parse_broker_url(self.broker)
            if url.password and url.password != REDACTED:
                secret = url.password
            # the field keeps the URL with the password replaced; the password lives off-field
            object.__setattr__(self, "broker", redact_url(self.broker.strip()))
        object.__setattr__(self, "_broker_password", secret)
        if secret and self.password_file:
            raise ValueError("broker has a password and password_file is given too; give the password once")
        if self.password_file:
            read_password_file(self.password_file)
        for name in _TLS_FIELDS:
            if getattr(self, name):
                _check_file(name, getattr(self, name))
        if self.key_file and not self.cert_file:
            raise ValueError("key_file needs cert_file (the client certificate it belongs to)")
        given = [n for n in ("username", "password_file", *_TLS_FIELDS) if getattr(self, n)]
        if given and (self.transport != "mqtt" or self.broker == ""):
            raise ValueError(f"{given[0]} is for a real MQTT broker; give --broker mqtt://host:port "
                             f"(or mqtts://) with it")
        if self.broker not in ("", "env"):
            self.mqtt_endpoint()                     # user name, TLS fields vs scheme

    def redacted(self, params: dict) -> dict:
        """cbtools.stage.config_dict's hook (provenance, cache keys): the broker URL without its
        password. Already so on the field (see __post_init__); kept as a second line of defence."""
        if isinstance(params.get("broker"), str):
            params["broker"] = redact_url(params["broker"])
        return params

    def broker_url(self) -> str:
        """'' for the embedded broker, else the broker URL (the password shown as ***)."""
        if self.broker == "env":
            return redact_url(os.environ.get(C.ENV_BROKER, "").strip())
        return self.broker

    def mqtt_endpoint(self) -> MqttEndpoint | None:
        """The real broker to use, with credentials and TLS files; None: start the embedded one.

        Read at call time: $CBTOOLS_MQTT_BROKER (broker 'env'), $CBTOOLS_MQTT_USERNAME,
        $CBTOOLS_MQTT_PASSWORD and the password file. Precedence: the URL's user and password,
        then username / password_file, then the environment. BadInput names what is wrong."""
        if self.transport != "mqtt":
            return None
        if self.broker == "env":
            raw = os.environ.get(C.ENV_BROKER, "").strip()
            if not raw:
                return None                          # the pipelines' fallback: embedded broker
            try:
                url = parse_broker_url(raw, what=f"${C.ENV_BROKER}")
            except ValueError as e:
                raise BadInput(str(e)) from None
            secret = url.password if url.password != REDACTED else ""
        elif self.broker:
            url = parse_broker_url(self.broker)
            secret = getattr(self, "_broker_password", "")
        else:
            return None
        user = url.username
        if user and self.username and user != self.username:
            raise BadInput(f"broker names user '{user}' and username is '{self.username}'; give one")
        user = user or self.username or os.environ.get(C.ENV_USERNAME, "")
        if secret and self.password_file:
            raise BadInput("broker has a password and password_file is given too; give the password once")
        password, source = secret, "the broker URL"
        if not password and self.password_file:
            password, source = read_password_file(self.password_file), f"password_file '{self.password_file}'"
        if not password and os.environ.get(C.ENV_PASSWORD):
            password, source = os.environ[C.ENV_PASSWORD], f"${C.ENV_PASSWORD}"
        if password and not user:
            raise BadInput(f"a password is given ({source}) but no user name; put it in the broker URL "
                           f"(mqtt://user@host), --username or ${C.ENV_USERNAME}")
        tls_given = [n for n in _TLS_FIELDS if getattr(self, n)]
        if tls_given and not url.tls:
            raise BadInput(f"{tls_given[0]} is for TLS, but the broker {url} is plain MQTT; use mqtts://")
        return MqttEndpoint(url, user, password, self.ca_file, self.cert_file, self.key_file)

    @property
    def effective_rate(self) -> float:
        if self.rate:
            return self.rate
        if self.trajectory == "reach":
            return C.REACH_RATE_HZ
        return 250.0 if self.transport == "mqtt" else 1000.0

    @property
    def effective_state_rate(self) -> float:
        return self.state_rate or self.effective_rate

    def topics(self) -> tuple[str, str]:
        return (self.command_topic or C.command_topic(self.robot), self.state_topic or C.state_topic(self.robot))


@dataclass(frozen=True)
class TwinAnalyzeConfig:
    lag_compensation: bool = False
    """Also give the errors after removing the estimated lag, as a labelled second table (default: the
    seed's definition only, no lag removed)."""
    max_lag_s: float = 1.0
    """Largest lag searched, seconds."""
    reach_tol_rad: float = param(0.001, min=0, min_exclusive=True, max=1.0,
                                 help="VtoP time stops when a physical state reports the commanded pose "
                                      "reached: every joint within this, rad (E1: the same number in m).")

    def __post_init__(self) -> None:
        if not isinstance(self.lag_compensation, bool):
            raise ValueError(f"lag_compensation must be true or false, got {self.lag_compensation!r}")
        if not 0 < _number(self, "max_lag_s") <= 10:
            raise ValueError(f"max_lag_s must be in (0, 10] s, got {self.max_lag_s}")
        if not 0 < _number(self, "reach_tol_rad") <= 1:
            raise ValueError(f"reach_tol_rad must be in (0, 1] rad, got {self.reach_tol_rad}")
