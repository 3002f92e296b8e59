"""LogReader: validated access to one MCAP file's channels, messages, metadata, attachments."""

from __future__ import annotations

import fnmatch
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Iterator

from mcap.exceptions import McapError
from mcap.reader import make_reader

from cbtools.errors import BadInput
from cbtools.log.cdr import Codec, Message
from cbtools.log.schema import full_name, registry_from_definition
from cbtools.log.writer import PROVENANCE_RECORD

MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class ChannelInfo:
    topic: str
    schema: str
    count: int
    id: int = 0


@dataclass(frozen=True)
class LogMessage:
    topic: str
    schema: str
    log_time_ns: int
    msg: Message


@dataclass(frozen=True)
class Attachment:
    name: str
    media_type: str
    data: bytes
    log_time_ns: int


def check_mcap_file(path: Path) -> None:
    """BadInput unless `path` is a complete MCAP file (present, non-empty, both magics)."""
    if not path.exists():
        raise BadInput(f"{path}: no such file")
    if path.is_dir():
        raise BadInput(f"{path}: is a directory, expected an MCAP file")
    size = path.stat().st_size
    if size == 0:
        raise BadInput(f"{path}: file is empty, expected an MCAP log")
    with open(path, "rb") as f:
        head = f.read(len(MAGIC))
        if head != MAGIC:
            raise BadInput(f"{path}: not an MCAP file (it does not start with the MCAP magic)")
        f.seek(max(0, size - len(MAGIC)))
        if size < 2 * len(MAGIC) or f.read(len(MAGIC)) != MAGIC:
            raise BadInput(f"{path}: MCAP file is cut off (no footer); "
                           "was the writer interrupted?")


def is_glob(pattern: str) -> bool:
    return any(c in pattern for c in "*?[")


class LogReader:
    """Read one MCAP log. Raises BadInput for empty, non-MCAP or truncated files."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        check_mcap_file(self.path)
        self._file = open(self.path, "rb")
        try:
            self._reader = make_reader(self._file)
            self._summary = self._reader.get_summary()
        except (McapError, ValueError, OSError, EOFError) as exc:
            self._file.close()
            raise BadInput(f"{self.path}: MCAP file is damaged ({exc})") from None
        if self._summary is None:
            self._file.close()
            raise BadInput(f"{self.path}: MCAP file has no summary section; "
                           "re-index it with `mcap recover`")
        self._codecs: dict[int, Codec] = {}

    # ------------------------------------------------------------------ channels
    def channels(self) -> list[ChannelInfo]:
        s = self._summary
        stats = s.statistics
        counts = stats.channel_message_counts if stats else {}
        out = []
        for cid, ch in sorted(s.channels.items()):
            schema = s.schemas.get(ch.schema_id)
            out.append(ChannelInfo(ch.topic, full_name(schema.name) if schema else "",
                                   counts.get(cid, 0), id=cid))
        return sorted(out, key=lambda c: c.topic)

    def time_span(self) -> tuple[int | None, int | None]:
        st = self._summary.statistics
        if st is None or st.message_count == 0:
            return None, None
        return st.message_start_time, st.message_end_time

    def topics(self, pattern: str | None = None) -> list[str]:
        """Topics matching a glob anchored at both ends (`/tf` does not match `/tf_static`)."""
        topics = sorted({c.topic for c in self.channels()})
        if pattern is None:
            return topics
        return [t for t in topics if fnmatch.fnmatchcase(t, pattern)]

    def resolve(self, topics: str | Iterable[str] | None) -> list[str]:
        """Globs/exact names -> topics in the log; an exact name that is absent is BadInput."""
        if topics is None:
            return self.topics()
        patterns = [topics] if isinstance(topics, str) else list(topics)
        found: list[str] = []
        for p in patterns:
            hits = self.topics(p)
            if not hits and not is_glob(p):
                raise BadInput(self._missing(p))
            found += [h for h in hits if h not in found]
        return found

    def _missing(self, topic: str) -> str:
        have = ", ".join(self.topics()) or "no topics at all"
        return f"{self.path}: topic '{topic}' is not in the log; it has: {have}"

    def require(self, topic: str, schema: str | None = None) -> ChannelInfo:
        """The channel of `topic`, checked to carry `schema`; BadInput naming what is there."""
        for c in self.channels():
            if c.topic == topic:
                if schema is not None and c.schema != full_name(schema):
                    raise BadInput(f"{self.path}: topic '{topic}' carries {c.schema}, "
                                   f"expected {full_name(schema)}")
                return c
        raise BadInput(self._missing(topic))

    def definition(self, channel_id: int) -> tuple[str, str]:
        """(schema name, full ros2msg definition text) of a channel, e.g. to copy it raw."""
        ch = self._summary.channels[channel_id]
        schema = self._summary.schemas[ch.schema_id]
        return schema.name, schema.data.decode()

    # ------------------------------------------------------------------ messages
    def codec(self, channel_id: int) -> Codec:
        codec = self._codecs.get(channel_id)
        if codec is None:
            ch = self._summary.channels[channel_id]
            schema = self._summary.schemas[ch.schema_id]
            if schema.encoding != "ros2msg" or ch.message_encoding != "cdr":
                raise BadInput(f"{self.path}: topic '{ch.topic}' is {schema.encoding}/"
                               f"{ch.message_encoding}, expected ros2msg/cdr")
            name = full_name(schema.name)
            reg = registry_from_definition(name, schema.data.decode())
            codec = self._codecs[channel_id] = Codec(name, reg)
        return codec

    def raw_messages(self, topics: str | Iterable[str] | None = None,
                     start_ns: int | None = None, end_ns: int | None = None,
                     log_time_order: bool = True):
        """(channel, mcap Message) pairs; end_ns is inclusive."""
        names = self.resolve(topics)
        if not names:
            return
        try:
            for _, channel, message in self._reader.iter_messages(
                    topics=names, starting_at=start_ns, ending_at=end_ns,
                    log_time_order=log_time_order):
                yield channel, message
        except (McapError, ValueError, EOFError) as exc:
            raise BadInput(f"{self.path}: MCAP file is damaged ({exc})") from None

    def messages(self, topics: str | Iterable[str] | None = None,
                 start_ns: int | None = None, end_ns: int | None = None) -> Iterator[LogMessage]:
        """Decoded messages of the topics (globs or names), in log-time order."""
        for channel, message in self.raw_messages(topics, start_ns, end_ns):
            codec = self.codec(channel.id)
            try:
                msg = codec.decode(message.data)
            except Exception as exc:  # noqa: BLE001 - any decode failure is bad data
                raise BadInput(f"{self.path}: message on '{channel.topic}' at "
                               f"{message.log_time} ns does not decode as "
                               f"{codec.type_name} ({exc})") from None
            yield LogMessage(channel.topic, codec.type_name, message.log_time, msg)

    # ------------------------------------------------------------------ records
    def metadata(self) -> dict[str, dict[str, str]]:
        out = {}
        try:
            for m in self._reader.iter_metadata():
                out[m.name] = dict(m.metadata)
        except (McapError, ValueError, EOFError) as exc:
            raise BadInput(f"{self.path}: MCAP metadata is damaged ({exc})") from None
        return out

    def provenance(self) -> dict | None:
        """The `cbtools.stage` record with params/inputs parsed from JSON, or None."""
        rec = self.metadata().get(PROVENANCE_RECORD)
        if rec is None:
            return None
        out: dict = dict(rec)
        for key in ("params", "inputs"):
            if key in out:
                try:
                    out[key] = json.loads(out[key])
                except json.JSONDecodeError:
                    pass
        return out

    def attachments(self) -> list[Attachment]:
        try:
            return [Attachment(a.name, a.media_type, bytes(a.data), a.log_time)
                    for a in self._reader.iter_attachments()]
        except (McapError, ValueError, EOFError) as exc:
            raise BadInput(f"{self.path}: MCAP attachments are damaged ({exc})") from None

    def attachment(self, name: str) -> Attachment:
        for a in self.attachments():
            if a.name == name:
                return a
        have = ", ".join(a.name for a in self.attachments()) or "none"
        raise BadInput(f"{self.path}: no attachment named '{name}'; it has: {have}")

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> LogReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
