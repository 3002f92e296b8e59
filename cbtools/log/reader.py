"""LogReader: validated access to one MCAP file's channels, messages, metadata, attachments.

Everything read from the file is data to check, not to trust: a damaged or crafted log ends
in one `BadInput` naming the file (and the chunk offset, topic, schema or log time), never
in a traceback, an unbounded allocation or a loop without end. The chunks are read by its
base class, `cbtools.log.chunks.ChunkReader`, not by the `mcap` library.
"""

from __future__ import annotations

import fnmatch
import json
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.reader import SeekingReader

from cbtools.errors import BadInput
from cbtools.log import limits
from cbtools.log.cdr import Codec
from cbtools.log.chunks import ChunkReader, _reason, check_mcap_file
from cbtools.log.message import Message
from cbtools.log.msgdef import full_name, is_type_name, quote
from cbtools.log.schema import default_registry, registry_from_definition
from cbtools.log.writer import PROVENANCE_RECORD


@dataclass(frozen=True)
class ChannelInfo:
    topic: str
    schema: str
    count: int | None
    """Messages on the channel: from the statistics record, else from the message index;
    None when the log has neither (the count is unknown without reading every chunk)."""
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


def is_glob(pattern: str) -> bool:
    return any(c in pattern for c in "*?[")


def _with_defaults(decode, name: str, missing: int):
    """`decode` of an older definition of a known type, giving the registry's message class
    with the `missing` last fields at their defaults."""
    import copy

    from cbtools.log.cdr import codec_for

    known = codec_for(name, default_registry())
    template = known.decode(known.encode({}))
    cls = type(template)
    names = cls.__slots__
    have, extra = names[:len(names) - missing], names[len(names) - missing:]
    defaults = [(n, getattr(template, n)) for n in extra]

    def decode_known(data):
        old = decode(data)
        out = cls.__new__(cls)
        for n in have:
            setattr(out, n, getattr(old, n))
        for n, value in defaults:
            setattr(out, n, copy.copy(value))
        return out

    return decode_known


class LogReader(ChunkReader):
    """Read one MCAP log. Raises BadInput for empty, non-MCAP, truncated or damaged files."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        check_mcap_file(self.path)
        self._file = open(self.path, "rb")  # noqa: SIM115 - the reader owns the handle; close() closes it
        self._size = os.fstat(self._file.fileno()).st_size
        try:
            self._reader = SeekingReader(self._file, record_size_limit=limits.MAX_RECORD_BYTES)
            self._summary = self._reader.get_summary()
        except Exception as exc:  # noqa: BLE001 - the mcap library parsing this file's bytes
            self._file.close()
            raise BadInput(f"{self.path}: MCAP file is damaged ({_reason(exc)})") from None
        if self._summary is None:
            self._file.close()
            raise BadInput(f"{self.path}: MCAP file has no summary section; "
                           "re-index it with `mcap recover`")
        self._codecs: dict[int, Codec] = {}
        self._checked: set[int] = set()
        self._counts: dict[int, int] | bool | None = False  # False: not computed yet

    # ------------------------------------------------------------------ channels
    def _schema_name(self, channel) -> str:
        schema = self._summary.schemas.get(channel.schema_id)
        if schema is None:
            return ""
        return full_name(schema.name) if is_type_name(schema.name) else quote(schema.name, 60)

    def channels(self) -> list[ChannelInfo]:
        """Every channel; `schema` is the full type name, or, when the log's is not a type
        name, that name quoted and escaped (one line, never equal to a type name)."""
        s = self._summary
        counts = self.message_counts()
        out = [ChannelInfo(ch.topic, self._schema_name(ch),
                           None if counts is None else counts.get(cid, 0), id=cid)
               for cid, ch in sorted(s.channels.items())]
        return sorted(out, key=lambda c: c.topic)

    def message_counts(self) -> dict[int, int] | None:
        """Channel id -> message count (statistics, else message indexes), None if unknown."""
        if self._counts is False:
            stats = self._summary.statistics
            self._counts = (dict(stats.channel_message_counts) if stats is not None
                            else self._index_counts())
        return self._counts

    def time_span(self) -> tuple[int | None, int | None]:
        st = self._summary.statistics
        if st is not None:
            if st.message_count == 0:
                return None, None
            return st.message_start_time, st.message_end_time
        idxs = self._summary.chunk_indexes
        if not idxs:
            return None, None
        return (min(i.message_start_time for i in idxs), max(i.message_end_time for i in idxs))

    def topics(self, pattern: str | None = None) -> list[str]:
        """Topics matching a glob anchored at both ends (`/tf` does not match `/tf_static`)."""
        topics = sorted({c.topic for c in self._summary.channels.values()})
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
        have = ", ".join(quote(t, 60)[1:-1] for t in self.topics()[:50]) or "no topics at all"
        return f"{self.path}: topic {quote(topic)} is not in the log; it has: {have}"

    def require(self, topic: str, schema: str | None = None) -> ChannelInfo:
        """The channel of `topic`, checked to carry `schema`; BadInput naming what is there."""
        for c in self.channels():
            if c.topic == topic:
                if schema is not None and c.schema != full_name(schema):
                    raise BadInput(f"{self.path}: topic {quote(topic)} carries "
                                   f"{c.schema}, expected {full_name(schema)}")
                return c
        raise BadInput(self._missing(topic))

    def definition(self, channel_id: int) -> tuple[str, str]:
        """(schema name, full ros2msg definition text) of a channel, e.g. to copy it raw;
        checked to be a valid definition first (`check_schema`)."""
        self.check_schema(channel_id)
        ch = self._summary.channels[channel_id]
        schema = self._summary.schemas[ch.schema_id]
        return full_name(schema.name), schema.data.decode()

    # ------------------------------------------------------------------ schemas
    def _where(self, channel_id: int) -> str:
        ch = self._summary.channels[channel_id]
        return f"{self.path}: topic {quote(ch.topic)}"

    def _registry(self, channel_id: int):
        """(type name, registry of the channel's own definition), checked; BadInput naming
        file, topic and schema for anything a codec could not be generated from."""
        ch = self._summary.channels[channel_id]
        schema = self._summary.schemas.get(ch.schema_id)
        where = self._where(channel_id)
        if schema is None:
            raise BadInput(f"{where} has no schema (schema id {ch.schema_id}); "
                           "expected a ros2msg schema")
        if schema.encoding != "ros2msg" or ch.message_encoding != "cdr":
            raise BadInput(f"{where} is {quote(schema.encoding)[1:-1]}/"
                           f"{quote(ch.message_encoding)[1:-1]}, expected ros2msg/cdr")
        if not is_type_name(schema.name):
            raise BadInput(f"{where}: schema name {quote(schema.name)} is not a ROS 2 message "
                           "type name (expected pkg/msg/Type)")
        name = full_name(schema.name)
        try:
            reg = registry_from_definition(name, schema.data)
            reg.check(name)
        except BadInput as exc:
            raise BadInput(f"{where}: {exc}") from None
        return name, reg

    def check_schema(self, channel_id: int) -> None:
        """BadInput unless the channel's schema is a valid ros2msg definition of its type."""
        if channel_id not in self._checked:
            self._registry(channel_id)
            self._checked.add(channel_id)

    def layout(self, channel_id: int) -> tuple:
        """The wire layout of the channel's own definition (`SchemaRegistry.layout`): equal
        layouts decode the same bytes the same way, whatever the comments."""
        name, reg = self._registry(channel_id)
        self._checked.add(channel_id)
        return reg.layout(name)

    def codec(self, channel_id: int) -> Codec:
        """The decoder of a channel, from the log's own definition. A type the schema
        registry knows must have the registry's layout, or one that only appends fields to
        it or lacks some of its last fields (another version of the type: the missing ones
        then decode as their defaults); anything else is another type's text, BadInput."""
        codec = self._codecs.get(channel_id)
        if codec is None:
            name, reg = self._registry(channel_id)
            where = self._where(channel_id)
            try:
                codec = Codec(name, reg)
                missing = self._check_layout(name, reg, where)
                if missing:  # messages of the registry's type; read_frame takes this too
                    codec.decode = _with_defaults(codec.decode, name, missing)
                    codec.older = True
            except BadInput as exc:
                if str(exc).startswith(where):
                    raise
                raise BadInput(f"{where}: {exc}") from None
            self._codecs[channel_id] = codec
            self._checked.add(channel_id)
        return codec

    @staticmethod
    def _check_layout(name: str, reg, where: str) -> int:
        """How many trailing fields of the registry's `name` the log's definition lacks."""
        known = default_registry()
        if name not in known.names():
            return 0
        try:
            expected = known.layout(name)
        except BadInput:
            return 0
        have = reg.layout(name)
        if have[:len(expected)] == expected:
            return 0
        if have and expected[:len(have)] == have:
            return len(expected) - len(have)
        mine = ", ".join(f[0] for f in have) or "none"
        theirs = ", ".join(f[0] for f in expected) or "none"
        raise BadInput(f"{where}: schema {name} has a definition that is not {name}'s "
                       f"(fields: {quote(mine, 120)[1:-1]}; expected {theirs})")

    # ------------------------------------------------------------------ messages
    def raw_messages(self, topics: str | Iterable[str] | None = None,
                     start_ns: int | None = None, end_ns: int | None = None,
                     log_time_order: bool = True):
        """(channel, mcap Message) pairs in log-time order; end_ns is inclusive."""
        names = set(self.resolve(topics))
        if not names:
            return
        ids = {cid for cid, ch in self._summary.channels.items() if ch.topic in names}
        if self._summary.chunk_indexes:
            yield from self._iter_chunked(ids, start_ns, end_ns)
            return
        try:  # not chunked: the library reads the data section linearly
            for _, channel, message in self._reader.iter_messages(
                    topics=sorted(names), starting_at=start_ns,
                    ending_at=end_ns, log_time_order=log_time_order):
                if len(message.data) > limits.MAX_RECORD_BYTES:
                    raise BadInput(f"{self.path}: message at {message.log_time} ns is larger "
                                   f"than {limits.MAX_RECORD_BYTES} bytes")
                yield channel, message
        except BadInput:
            raise
        except Exception as exc:  # noqa: BLE001 - the mcap library parsing this file's bytes
            raise BadInput(f"{self.path}: MCAP file is damaged ({_reason(exc)})") from None

    def messages(self, topics: str | Iterable[str] | None = None,
                 start_ns: int | None = None, end_ns: int | None = None) -> Iterator[LogMessage]:
        """Decoded messages of the topics (globs or names), in log-time order."""
        codecs = self._codecs
        for channel, message in self.raw_messages(topics, start_ns, end_ns):
            codec = codecs.get(channel.id) or self.codec(channel.id)
            try:
                msg = codec.decode(message.data)
            except BadInput as exc:
                raise BadInput(f"{self.path}: topic {quote(channel.topic)}: message at "
                               f"{message.log_time} ns {exc}") from None
            yield LogMessage(channel.topic, codec.type_name, message.log_time, msg)

    # ------------------------------------------------------------------ records
    def metadata(self) -> dict[str, dict[str, str]]:
        out = {}
        try:
            for m in self._reader.iter_metadata():
                out[m.name] = dict(m.metadata)
        except Exception as exc:  # noqa: BLE001 - the mcap library parsing this file's bytes
            raise BadInput(f"{self.path}: MCAP metadata is damaged ({_reason(exc)})") from None
        return out

    def provenance(self) -> dict | None:
        """The `cbtools.stage` record with params/inputs parsed from JSON, or None.

        `params` is a dict and `inputs` a list of {"path", "sha256"} dicts of strings when
        the record holds them so; otherwise they stay the text they were."""
        rec = self.metadata().get(PROVENANCE_RECORD)
        if rec is None:
            return None
        out: dict = dict(rec)
        for key, ok in (("params", lambda v: isinstance(v, dict)),
                        ("inputs", lambda v: isinstance(v, list) and all(
                            isinstance(i, dict) and isinstance(i.get("path"), str)
                            and isinstance(i.get("sha256"), str) for i in v))):
            if key in out:
                try:
                    value = json.loads(out[key])
                except (ValueError, RecursionError):
                    continue
                if ok(value):
                    out[key] = value
        return out

    def attachments(self) -> list[Attachment]:
        try:
            return [Attachment(a.name, a.media_type, bytes(a.data), a.log_time)
                    for a in self._reader.iter_attachments()]
        except Exception as exc:  # noqa: BLE001 - the mcap library parsing this file's bytes
            raise BadInput(f"{self.path}: MCAP attachments are damaged ({_reason(exc)})") from None

    def attachment(self, name: str) -> Attachment:
        for a in self.attachments():
            if a.name == name:
                return a
        have = ", ".join(quote(a.name, 60)[1:-1] for a in self.attachments()) or "none"
        raise BadInput(f"{self.path}: no attachment named {quote(name)}; it has: {have}")

    def validate(self, records: bool = True) -> tuple[dict[int, int], int | None, int | None]:
        """Read every chunk once (sizes, decompression, CRC, record lengths), attachments and
        metadata: BadInput for the first damaged one. Returns what the reading counted:
        ({channel id: messages}, first log time, last log time), whatever the summary says.
        `records=False` leaves attachments and metadata to the caller.

        For `info`, and before handing the file to a reader that cannot be trusted with a
        damaged file (Rerun's MCAP loader spins forever on a corrupt chunk)."""
        counts: dict[int, int] = {}
        lo = hi = None
        if self._summary.chunk_indexes:
            for idx in sorted(self._summary.chunk_indexes, key=lambda i: i.chunk_start_offset):
                c, a, b = self._count_chunk(idx)
                for cid, n in c.items():
                    counts[cid] = counts.get(cid, 0) + n
                if a is not None:
                    lo = a if lo is None else min(lo, a)
                    hi = b if hi is None else max(hi, b)
        else:
            for channel, message in self.raw_messages():
                counts[channel.id] = counts.get(channel.id, 0) + 1
                t = message.log_time
                lo = t if lo is None else min(lo, t)
                hi = t if hi is None else max(hi, t)
        if records:  # (`info` reads them itself)
            self.attachments()
            self.metadata()
        return counts, lo, hi

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> LogReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
