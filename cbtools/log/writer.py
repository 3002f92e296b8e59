"""LogWriter: ros2-profile MCAP output, written atomically, with provenance and attachments."""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from mcap.writer import CompressionType, Writer

from cbtools.errors import BadInput
from cbtools.log.atomic import AtomicFile
from cbtools.log.cdr import codec_for
from cbtools.log.msgdef import full_name
from cbtools.log.schema import SchemaRegistry, default_registry

PROVENANCE_RECORD = "cbtools.stage"


@dataclass
class Provenance:
    """What made a log: the `cbtools.stage` metadata record (docs/architecture.md §1)."""

    stage: str
    params: dict = field(default_factory=dict)
    inputs: list[dict] = field(default_factory=list)
    """[{"path": str, "sha256": str}] for every input file."""
    seed: int | None = None
    version: str = ""
    start_time: str = ""
    end_time: str = ""

    def record(self) -> dict[str, str]:
        from cbtools import __version__

        return {
            "stage": self.stage,
            "cbtools_version": self.version or __version__,
            "params": json.dumps(self.params, sort_keys=True, default=str),
            "inputs": json.dumps(self.inputs),
            "seed": "" if self.seed is None else str(self.seed),
            "start_time": self.start_time,
            "end_time": self.end_time or rfc3339_now(),
        }


def rfc3339_now() -> str:
    t = time.time()
    return time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(t)) + f".{int(t % 1 * 1e6):06d}Z"


def stamp(t_ns: int) -> dict:
    """builtin_interfaces/Time for a time in ns."""
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def to_ns(stamp_msg) -> int:
    """builtin_interfaces/Time (object or dict) -> ns."""
    if isinstance(stamp_msg, dict):
        return int(stamp_msg["sec"]) * 1_000_000_000 + int(stamp_msg["nanosec"])
    return int(stamp_msg.sec) * 1_000_000_000 + int(stamp_msg.nanosec)


class LogWriter:
    """Writes one MCAP file: `OUT.<token>.partial` while open, moved to `OUT` on a clean exit.

    The temporary file is this writer's alone (created exclusively, never through a link);
    an existing OUT must be a regular file and needs `force`; and without `force` a file
    that another process put at OUT meanwhile is never replaced (see `cbtools.log.atomic`).

    >>> with LogWriter("out.mcap") as w:
    ...     w.write("/chatter", "std_msgs/msg/String", {"data": "hi"}, log_time_ns=0)
    """

    def __init__(self, path: str | os.PathLike, *, provenance: Provenance | None = None,
                 force: bool = False, registry: SchemaRegistry | None = None,
                 compression: str = "zstd", chunk_size: int = 1 << 20):
        self.path = Path(path)
        if compression not in ("zstd", "lz4", "none"):
            raise ValueError(f"compression '{compression}': expected zstd, lz4 or none")
        self.provenance = provenance
        self.registry = registry or default_registry()
        self._channels: dict[tuple[str, str], tuple[int, object]] = {}
        self._schemas: dict[str, int] = {}
        self._definitions: dict[str, str] = {}
        self._counts: dict[int, int] = {}
        self._out = AtomicFile(self.path, force=force)
        self.partial = self._out.partial
        self._file = self._out.file
        self._closed = False
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}[compression]
        try:
            self._mcap = Writer(self._file, chunk_size=chunk_size, compression=comp)
            self._mcap.start(profile="ros2", library="cbtools")
        except BaseException:
            self.abort()
            raise

    # ------------------------------------------------------------------ writing
    def channel(self, topic: str, schema: str) -> int:
        """The channel id for (topic, type), registering schema and channel on first use."""
        key = (topic, schema)
        entry = self._channels.get(key)
        if entry is None:
            name = full_name(schema)
            if name not in self._schemas:
                text = self.registry.definition_text(name)
                self._schemas[name] = self._mcap.register_schema(
                    name=name, encoding="ros2msg", data=text.encode())
                self._definitions[name] = text.strip()
            for (t, s) in self._channels:
                if t == topic:
                    raise BadInput(f"topic {topic} already carries {s}, not {name}")
            cid = self._mcap.register_channel(topic=topic, message_encoding="cdr",
                                              schema_id=self._schemas[name])
            entry = self._channels[key] = (cid, codec_for(name, self.registry).encode)
            self._counts[cid] = 0
        return entry[0]

    def raw_channel(self, topic: str, schema: str, definition: str) -> int:
        """A channel for already-encoded CDR with the definition text it came with (copying)."""
        name = full_name(schema)
        key = (topic, name)
        if key not in self._channels:
            sid = self._schemas.get(name)
            if sid is None:
                sid = self._schemas[name] = self._mcap.register_schema(
                    name=name, encoding="ros2msg", data=definition.encode())
                self._definitions[name] = definition.strip()
            elif self._definitions.get(name, definition.strip()) != definition.strip():
                # one definition per type name: readers look definitions up by name
                raise BadInput(f"topic {topic}: type {name} comes with a definition that differs "
                               "from the one already in this output; a log holds one per type")
            cid = self._mcap.register_channel(topic=topic, message_encoding="cdr", schema_id=sid)
            self._channels[key] = (cid, None)
            self._counts[cid] = 0
        return self._channels[key][0]

    def write(self, topic: str, schema: str, msg, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Encode `msg` (a dict, or a decoded message) as `schema` on `topic`."""
        entry = self._channels.get((topic, schema))
        if entry is None:
            self.channel(topic, schema)
            entry = self._channels[(topic, schema)]
        cid, encode = entry
        self.write_raw(cid, encode(msg), log_time_ns, publish_time_ns)

    def write_raw(self, channel_id: int, data: bytes, log_time_ns: int,
                  publish_time_ns: int | None = None) -> None:
        seq = self._counts[channel_id]
        self._counts[channel_id] = seq + 1
        t = int(log_time_ns)
        self._mcap.add_message(channel_id=channel_id, log_time=t, data=data,
                               publish_time=t if publish_time_ns is None else int(publish_time_ns),
                               sequence=seq)

    def attach(self, name: str, data: bytes, media_type: str, log_time_ns: int = 0) -> None:
        """An artifact that is not a time series (weights, annotation files, configs)."""
        self._mcap.add_attachment(create_time=time.time_ns(), log_time=int(log_time_ns),
                                  name=name, media_type=media_type, data=data)

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self._mcap.add_metadata(name, {k: str(v) for k, v in data.items()})

    # ------------------------------------------------------------------ closing
    def close(self) -> Path:
        """Finish the file and move it into place."""
        if self._closed:
            return self.path
        try:
            if self.provenance is not None:
                self._mcap.add_metadata(PROVENANCE_RECORD, self.provenance.record())
            self._mcap.finish()
        except BaseException:
            self.abort()
            raise
        self._closed = True
        self._out.commit()
        return self.path

    def abort(self) -> None:
        """Drop everything written: no output, no .partial."""
        if not self._closed:
            self._closed = True
            self._out.abort()

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
