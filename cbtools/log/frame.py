"""read_frame: one topic of a log as a polars DataFrame, one row per message.

Columns: `log_time` (ns) first, then every field flattened with `_` (`header.stamp.sec` ->
`header_stamp_sec`); numeric arrays become list columns, `uint8[]` a binary column, arrays
of messages a list of structs.

Fast path (the common case: every message of the topic has the same byte layout, e.g. a
JointState stream with fixed joint names): chunks are decompressed and scanned for the
channel's message records directly, all payloads are gathered into one (N, L) byte matrix,
and each field becomes one strided numpy view of it. Anything else (varying string or
array lengths) takes the general path, which decodes message by message. Both give the same
frame; tests check that.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import polars as pl

from cbtools.errors import BadInput
from cbtools.log.cdrgen import _DTYPE
from cbtools.log.message import Message
from cbtools.log.msgdef import PRIMITIVE_SIZES, quote
from cbtools.log.reader import LogReader
from cbtools.log.schema import SchemaRegistry, default_registry

_U32 = struct.Struct("<I")
_TEMPLATE_ERRORS = (UnicodeDecodeError, struct.error, ValueError, IndexError)
_MAX_TEMPLATE_STRINGS = 1024
"""Arrays of more strings than this take the general path (one column per string here)."""
_POLARS = {
    "bool": pl.Boolean, "byte": pl.UInt8, "char": pl.UInt8, "int8": pl.Int8,
    "uint8": pl.UInt8, "int16": pl.Int16, "uint16": pl.UInt16, "int32": pl.Int32,
    "uint32": pl.UInt32, "float32": pl.Float32, "int64": pl.Int64, "uint64": pl.UInt64,
    "float64": pl.Float64,
}


def read_frame(path: str | Path, topic: str) -> pl.DataFrame:
    """All messages of `topic` in `path` as a DataFrame sorted by log_time."""
    with LogReader(path) as reader:
        channel = reader.require(topic)
        ids = {c.id for c in reader.channels() if c.topic == topic}
        codecs = [reader.codec(cid) for cid in sorted(ids)]  # checks every schema
        codec = reader.codec(channel.id)
        if len({c._registry.layout(c.type_name) for c in codecs}) > 1:
            types = ", ".join(sorted({c.type_name for c in codecs}))
            raise BadInput(f"{reader.path}: topic {quote(topic)} is on {len(ids)} channels "
                           f"with different definitions ({types}); a table needs one")
        registry, type_name = codec._registry, codec.type_name
        if any(getattr(c, "older", False) for c in codecs):  # an older definition: decoded
            types = _column_types(default_registry(), type_name)  # with the registry's
            return _general_frame(reader, topic, types)            # fields
        types = _column_types(registry, type_name, where=f"{reader.path}: topic {quote(topic)}")
        payloads = _chunk_payloads(reader, ids)
        if payloads is not None:
            times, matrix = payloads
            try:
                frame = _template_frame(type_name, registry, times, matrix)
            except _TEMPLATE_ERRORS:  # e.g. a string that is not UTF-8: the general path
                frame = None          # names the message
            if frame is not None:
                return frame
        return _general_frame(reader, topic, types)


# --------------------------------------------------------------------------- raw bytes
def _chunk_payloads(reader: LogReader, channel_ids: set[int]):
    """(log_times (N,), payloads (N, L) uint8) when all payloads share one length, else None."""
    summary = reader._summary
    if not summary.chunk_indexes:
        return None
    counts = reader.message_counts()
    total = None if counts is None else sum(counts.get(c, 0) for c in channel_ids)
    chunks = sorted(reader._chunks(channel_ids, None, None), key=lambda i: i.chunk_start_offset)
    times, rows = [], []
    size = None
    for idx in chunks:
        records, offs, lens = reader.message_offsets(idx, channel_ids)
        if not len(offs):
            continue
        if size is None:
            size = int(lens[0]) - 22
        if (lens != size + 22).any():
            return None
        buf = np.frombuffer(records, np.uint8)
        stride = size + 31  # opcode, length, channel, sequence, log_time, publish_time, data
        first, n = int(offs[0]), len(offs)
        if int(offs[-1]) - first == (n - 1) * stride:  # back to back (one channel): a view
            block = buf[first:first + n * stride].reshape(n, stride)
        else:
            block = buf[offs[:, None] + np.arange(stride)]
        times.append(block[:, 15:23].copy().view("<u8").ravel())
        rows.append(block[:, 31:])
    if size is None:
        return (None if total else
                (np.zeros(0, np.int64), np.zeros((0, 0), np.uint8)))
    log_times = np.concatenate(times).astype(np.int64)
    if total is not None and len(log_times) != total:
        return None
    matrix = np.concatenate(rows) if len(rows) > 1 else np.ascontiguousarray(rows[0])
    order = np.argsort(log_times, kind="stable")
    if (np.diff(order) != 1).any():
        log_times, matrix = log_times[order], matrix[order]
    return log_times, matrix


# --------------------------------------------------------------------------- fast path
def _trace(registry: SchemaRegistry, type_name: str, buf: bytes):
    """Walk the first payload: leaf columns with their byte offsets, and the structural
    (length/count) offsets that must hold the same bytes in every message."""
    leaves: list[tuple] = []
    structural: list[int] = []

    def walk(tname: str, prefix: str, o: int) -> int:
        fields = registry.get(tname).fields
        if not fields:
            return o + 1
        for f in fields:
            name = f"{prefix}{f.name}"
            if f.array is None and f.is_primitive:
                size = PRIMITIVE_SIZES[f.type]
                o += -(o - 4) % size
                leaves.append(("num", name, o, f.type, 1))
                o += size
            elif f.array is None and f.is_message:
                o = walk(f.type, name + "_", o)
            elif f.array is None:  # string
                o += -(o - 4) % 4
                structural.append(o)
                n = _U32.unpack_from(buf, o)[0]
                leaves.append(("str", name, o + 4, n))
                o += 4 + n
            else:
                if f.array == "fixed":
                    n = f.length
                else:
                    o += -(o - 4) % 4
                    structural.append(o)
                    n = _U32.unpack_from(buf, o)[0]
                    o += 4
                if f.is_primitive:
                    size = PRIMITIVE_SIZES[f.type]
                    if n:
                        o += -(o - 4) % size
                    kind = "bytes" if f.type in ("uint8", "byte", "char") else "arr"
                    leaves.append((kind, name, o, f.type, n))
                    o += size * n
                elif f.is_string:
                    if n > _MAX_TEMPLATE_STRINGS:
                        raise _NoTemplate
                    items = []
                    for _ in range(n):
                        o += -(o - 4) % 4
                        structural.append(o)
                        k = _U32.unpack_from(buf, o)[0]
                        items.append((o + 4, k))
                        o += 4 + k
                    leaves.append(("strs", name, items))
                else:
                    raise _NoTemplate
        return o

    end = walk(type_name, "", 4)
    if end != len(buf):
        raise _NoTemplate
    return leaves, structural


class _NoTemplate(Exception):
    pass


def _strings(matrix: np.ndarray, start: int, n: int) -> pl.Series:
    if n <= 1:
        return pl.Series([""], dtype=pl.String).extend_constant("", len(matrix) - 1)
    block = np.ascontiguousarray(matrix[:, start:start + n - 1])
    if (block == block[0]).all():  # the usual case: frame_id, joint names
        word = bytes(block[0]).decode()
        return pl.Series([word], dtype=pl.String).extend_constant(word, len(matrix) - 1)
    words = block.view(f"S{n - 1}").ravel().tolist()
    return pl.Series([w.decode() for w in words], dtype=pl.String)


def _template_frame(type_name, registry, times, matrix) -> pl.DataFrame | None:
    if len(matrix) == 0 or matrix.shape[1] < 4:
        return None
    if (matrix[:, 0] != 0).any() or (matrix[:, 1] != 1).any():
        return None  # not all little-endian CDR: the general path decodes (or refuses) each
    first = bytes(matrix[0])
    try:
        leaves, structural = _trace(registry, type_name, first)
    except (_NoTemplate, struct.error):
        return None
    for o in structural:
        col = np.ascontiguousarray(matrix[:, o:o + 4]).view("<u4").ravel()
        if (col != col[0]).any():
            return None
    columns: list[pl.Series] = [pl.Series("log_time", times, dtype=pl.Int64)]
    for leaf in leaves:
        kind, name = leaf[0], leaf[1]
        if kind == "num":
            _, _, o, ptype, _ = leaf
            size = PRIMITIVE_SIZES[ptype]
            values = np.ascontiguousarray(matrix[:, o:o + size]).view(_dtype(ptype)).ravel()
            columns.append(pl.Series(name, values).cast(_POLARS[ptype]))
        elif kind == "arr":
            _, _, o, ptype, n = leaf
            size = PRIMITIVE_SIZES[ptype]
            values = np.ascontiguousarray(matrix[:, o:o + size * n]).view(_dtype(ptype))
            values = values.reshape(len(matrix), n)
            columns.append(pl.Series(name, values).cast(pl.List(_POLARS[ptype])))
        elif kind == "bytes":
            _, _, o, _, n = leaf
            block = np.ascontiguousarray(matrix[:, o:o + n])
            columns.append(pl.Series(name, [r.tobytes() for r in block], dtype=pl.Binary))
        elif kind == "str":
            columns.append(_strings(matrix, leaf[2], leaf[3]).alias(name))
        else:  # strs
            parts = [_strings(matrix, o, k).alias(f"_{i}") for i, (o, k) in enumerate(leaf[2])]
            if parts:
                col = pl.DataFrame(parts).select(pl.concat_list(pl.all()).alias(name))[name]
            else:
                col = pl.Series(name, [[] for _ in range(len(matrix))], dtype=pl.List(pl.String))
            columns.append(col)
    return pl.DataFrame(columns)


def _dtype(ptype: str) -> str:
    return "u1" if ptype == "bool" else _DTYPE[ptype]


# --------------------------------------------------------------------------- general path
def _plain(value):
    if isinstance(value, Message):
        return {k: _plain(getattr(value, k)) for k in value.__slots__}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def _flatten(msg: Message, prefix: str, row: dict) -> None:
    for k in msg.__slots__:
        v = getattr(msg, k)
        if isinstance(v, Message):
            _flatten(v, f"{prefix}{k}_", row)
        else:
            row[f"{prefix}{k}"] = _plain(v)


def _column_types(registry: SchemaRegistry, type_name: str, where: str = "") -> dict:
    """Flattened column name -> polars dtype (None where polars infers: arrays of messages).

    BadInput when two fields flatten to one column name (`a.b` and `a_b`, or `log_time`)."""
    out: dict = {"log_time": pl.Int64}

    def walk(tname: str, prefix: str) -> None:
        for f in registry.get(tname).fields:
            name = prefix + f.name
            if name in out:
                raise BadInput(f"{where or type_name}: two fields of {type_name} become "
                               f"the column {quote(name)}; it cannot be a table")
            if f.array is None and f.is_message:
                walk(f.type, name + "_")
            elif f.is_message:
                out[name] = None
            elif f.array is None:
                out[name] = pl.String if f.is_string else _POLARS[f.type]
            elif f.type in ("uint8", "byte", "char"):
                out[name] = pl.Binary
            else:
                out[name] = pl.List(pl.String if f.is_string else _POLARS[f.type])

    walk(type_name, "")
    return out


def _general_frame(reader: LogReader, topic: str, types: dict) -> pl.DataFrame:
    rows = []
    for m in reader.messages(topic):
        row = {"log_time": m.log_time_ns}
        _flatten(m.msg, "", row)
        rows.append(row)
    schema = {k: v for k, v in types.items() if v is not None}
    if not rows:
        return pl.DataFrame({k: pl.Series([], dtype=v) for k, v in schema.items()})
    frame = pl.DataFrame(rows, infer_schema_length=None)
    return frame.with_columns([pl.col(k).cast(v) for k, v in schema.items() if k in frame.columns])
