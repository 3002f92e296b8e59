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
from cbtools.log.cdr import _DTYPE, Message
from cbtools.log.reader import LogReader
from cbtools.log.schema import PRIMITIVE_SIZES, SchemaRegistry, registry_from_definition

_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_OP_MESSAGE = 0x05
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
        summary = reader._summary
        schema = summary.schemas[summary.channels[channel.id].schema_id]
        registry = registry_from_definition(channel.schema, schema.data.decode())
        reader.codec(channel.id)  # checks the encodings
        payloads = _chunk_payloads(reader, channel.id)
        if payloads is not None:
            times, matrix = payloads
            frame = _template_frame(channel.schema, registry, times, matrix)
            if frame is not None:
                return frame
        return _general_frame(reader, topic, _column_types(registry, channel.schema))


# --------------------------------------------------------------------------- raw bytes
def _chunk_payloads(reader: LogReader, channel_id: int):
    """(log_times (N,), payloads (N, L) uint8) when all payloads share one length, else None."""
    summary = reader._summary
    if not summary.chunk_indexes or summary.statistics is None:
        return None
    total = summary.statistics.channel_message_counts.get(channel_id, 0)
    f = reader._file
    buffers, offsets, lengths = [], [], []
    for idx in summary.chunk_indexes:
        if channel_id not in idx.message_index_offsets:
            continue
        f.seek(idx.chunk_start_offset + 9 + 8 + 8 + 8 + 4)
        comp_len = _U32.unpack(f.read(4))[0]
        compression = f.read(comp_len).decode()
        rec_len = _U64.unpack(f.read(8))[0]
        data = f.read(rec_len)
        records = _decompress(data, compression, idx.uncompressed_size, reader.path)
        offs, lens = _scan(records, channel_id)
        buffers.append(np.frombuffer(records, np.uint8))
        offsets.append(offs)
        lengths.append(lens)
    if not buffers:
        return np.zeros(0, np.int64), np.zeros((0, 0), np.uint8)
    all_lens = np.concatenate(lengths)
    if len(all_lens) != total:
        return None
    if all_lens.size and (all_lens != all_lens[0]).any():
        return None
    size = int(all_lens[0]) if all_lens.size else 0
    times, rows = [], []
    for buf, offs in zip(buffers, offsets):
        if offs.size == 0:
            continue
        # message body: channel u16, sequence u32, log_time u64, publish_time u64, data
        idx = offs[:, None] + np.arange(6, 14)
        times.append(buf[idx].copy().view("<u8").ravel())
        rows.append(buf[offs[:, None] + 22 + np.arange(size)])
    log_times = np.concatenate(times).astype(np.int64)
    matrix = np.concatenate(rows)
    order = np.argsort(log_times, kind="stable")
    if (np.diff(order) != 1).any():
        log_times, matrix = log_times[order], matrix[order]
    return log_times, matrix


def _decompress(data: bytes, compression: str, size: int, path) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise BadInput(f"{path}: chunk compression '{compression}' is not supported")


def _scan(records: bytes, channel_id: int) -> tuple[np.ndarray, np.ndarray]:
    """Offsets (of the message body) and payload lengths of the channel's message records."""
    offs, lens = [], []
    pos, end = 0, len(records)
    unpack_u64, unpack_u16 = _U64.unpack_from, struct.Struct("<H").unpack_from
    while pos < end:
        length = unpack_u64(records, pos + 1)[0]
        if records[pos] == _OP_MESSAGE and unpack_u16(records, pos + 9)[0] == channel_id:
            offs.append(pos + 9)
            lens.append(length - 22)
        pos += 9 + length
    return np.asarray(offs, np.int64), np.asarray(lens, np.int64)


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
    if len(matrix) == 0:
        return None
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


def _column_types(registry: SchemaRegistry, type_name: str) -> dict:
    """Flattened column name -> polars dtype (None where polars infers: arrays of messages)."""
    out: dict = {"log_time": pl.Int64}

    def walk(tname: str, prefix: str) -> None:
        for f in registry.get(tname).fields:
            name = prefix + f.name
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
