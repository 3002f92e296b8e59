"""The MCAP file layer under `LogReader`: the bytes cbtools reads itself, not through `mcap`.

The magic at both ends of the file (`check_mcap_file`), the message index records after each
chunk, and the chunks. Each chunk is checked against `cbtools.log.limits` before it is
decompressed, decompressed with a bound, and its CRC verified; the records in it are walked
with their lengths checked (that is also faster than the `mcap` library's message queue).
A damaged or crafted file ends in one `BadInput` naming the file and the chunk offset.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
from mcap.records import Message as McapMessage

from cbtools.errors import BadInput
from cbtools.log import limits
from cbtools.log.msgdef import quote

MAGIC = b"\x89MCAP0\r\n"
_OP_MESSAGE_INDEX = 0x07
_OP_CHUNK = 0x06
_OP_MESSAGE = 0x05
_CHUNK_HEAD = struct.Struct("<BQQQQII")  # opcode, length, start, end, size, crc, len(compression)
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel, sequence, log_time, publish_time
_U64 = struct.Struct("<Q")
_U32 = struct.Struct("<I")
_U16 = struct.Struct("<H")
_RECORD_HEAD = struct.Struct("<BQ")


def check_mcap_file(path: Path) -> None:
    """BadInput unless `path` is a complete MCAP file (present, non-empty, both magics)."""
    if not path.exists():
        raise BadInput(f"{path}: no such file")
    if path.is_dir():
        raise BadInput(f"{path}: is a directory, expected an MCAP file")
    if not path.is_file():
        raise BadInput(f"{path}: is not a regular file, expected an MCAP file")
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


def _uniform_messages(records: bytes, pos: int, stride: int):
    """(record offsets, channel ids) when every record from `pos` to the end of the chunk
    is a message record of `stride` bytes, else None (checked with numpy)."""
    rest = len(records) - pos
    if rest % stride or rest // stride < 8:
        return None
    block = np.frombuffer(records, np.uint8, rest, pos).reshape(rest // stride, stride)
    if (block[:, 0] != _OP_MESSAGE).any():
        return None
    lengths = np.ascontiguousarray(block[:, 1:9]).view("<u8").ravel()
    if (lengths != stride - 9).any():
        return None
    channels = np.ascontiguousarray(block[:, 9:11]).view("<u2").ravel()
    return pos + stride * np.arange(rest // stride, dtype=np.int64), channels


def _reason(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:200]


class ChunkReader:
    """The chunk layer of `LogReader`, its base class: reads `self._file` (`self._size` bytes,
    `self.path` in messages) where the chunk indexes of `self._summary` point."""

    def _index_counts(self) -> dict[int, int] | None:
        """Counts from the message index records after each chunk, or None without them."""
        idxs = self._summary.chunk_indexes
        if not idxs:
            return None
        counts: dict[int, int] = {}
        for idx in idxs:
            if not idx.message_index_offsets or idx.message_index_length == 0:
                return None
            start = idx.chunk_start_offset + idx.chunk_length
            if (idx.message_index_length > limits.MAX_RECORD_BYTES
                    or start + idx.message_index_length > self._size):
                raise BadInput(f"{self.path}: message index of the chunk at offset "
                               f"{idx.chunk_start_offset} lies outside the file")
            self._file.seek(start)
            data = self._file.read(idx.message_index_length)
            pos = 0
            while pos + 9 <= len(data):
                op, length = _RECORD_HEAD.unpack_from(data, pos)
                if op == _OP_MESSAGE_INDEX and length >= 6 and pos + 15 <= len(data):
                    cid = struct.unpack_from("<H", data, pos + 9)[0]
                    n = _U32.unpack_from(data, pos + 11)[0] // 16
                    counts[cid] = counts.get(cid, 0) + n
                pos += 9 + length
        return counts

    def chunk_records(self, idx) -> bytes:
        """The decompressed records of the chunk a ChunkIndex points at, checked: declared
        sizes within `limits.MAX_RECORD_BYTES` and the file, decompression bounded, CRC."""
        off = idx.chunk_start_offset
        where = f"{self.path}: chunk at offset {off}"
        if not len(MAGIC) <= off <= self._size - _CHUNK_HEAD.size:
            raise BadInput(f"{where} lies outside the file ({self._size} bytes)")
        f = self._file
        f.seek(off)
        head = f.read(_CHUNK_HEAD.size)
        op, length, _, _, size, crc, clen = _CHUNK_HEAD.unpack(head)
        if op != _OP_CHUNK:
            raise BadInput(f"{where} is not a chunk record (opcode {op:#04x}); "
                           "the chunk index is damaged")
        if size > limits.MAX_RECORD_BYTES:
            raise BadInput(f"{where} declares {size} bytes uncompressed, more than "
                           f"{limits.MAX_RECORD_BYTES} (limits.MAX_RECORD_BYTES)")
        if clen > 32 or off + 9 + length > self._size:
            raise BadInput(f"{where} runs past the end of the file; the file is damaged")
        compression = f.read(clen)
        (dlen,) = _U64.unpack(f.read(8))
        if dlen > limits.MAX_RECORD_BYTES or dlen > length:
            raise BadInput(f"{where} declares {dlen} bytes of data in a record of {length}")
        data = f.read(dlen)
        if len(data) != dlen:
            raise BadInput(f"{where} runs past the end of the file; the file is damaged")
        records = self._decompress(data, compression, size, where)
        if len(records) != size:
            raise BadInput(f"{where} decompresses to {len(records)} bytes, not the {size} "
                           "it declares; the chunk is damaged")
        if crc and zlib.crc32(records) != crc:
            raise BadInput(f"{where} fails its CRC check; the chunk is damaged")
        return records

    @staticmethod
    def _decompress(data: bytes, compression: bytes, size: int, where: str) -> bytes:
        try:
            if compression == b"":
                return data
            if compression == b"zstd":
                import zstandard

                with zstandard.ZstdDecompressor().stream_reader(data) as r:
                    return r.read(size + 1) if size else r.read(1)
            if compression == b"lz4":
                import lz4.frame

                return lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size + 1)
        except Exception as exc:  # noqa: BLE001 - zstandard/lz4 errors on damaged data
            raise BadInput(f"{where}: {compression.decode(errors='replace')} data is "
                           f"damaged ({_reason(exc)})") from None
        raise BadInput(f"{where}: compression {quote(compression.decode(errors='replace'))} "
                       "is not supported (expected zstd, lz4 or none)")

    def scan_chunk(self, idx, channel_ids, start_ns=None, end_ns=None) -> tuple[list, bool]:
        """[(log_time, publish_time, sequence, channel_id, data)] of the chunk's messages on
        `channel_ids` in [start_ns, end_ns], in file order; and whether in log-time order."""
        records = self.chunk_records(idx)
        out = []
        append = out.append
        pos, n, last, ordered = 0, len(records), -1, True
        rec_head, msg_head = _RECORD_HEAD.unpack_from, _MESSAGE_HEAD.unpack_from
        lo = -1 if start_ns is None else start_ns
        hi = 1 << 64 if end_ns is None else end_ns
        while pos < n:
            if pos + 9 > n:
                raise BadInput(f"{self.path}: chunk at offset {idx.chunk_start_offset}: a "
                               f"record at byte {pos} is cut off; the chunk is damaged")
            op, length = rec_head(records, pos)
            body, pos = pos + 9, pos + 9 + length
            if pos > n:
                raise BadInput(f"{self.path}: chunk at offset {idx.chunk_start_offset}: the "
                               f"record at byte {body - 9} runs past the chunk's end; "
                               "the chunk is damaged")
            if op == _OP_MESSAGE:
                if length < 22:
                    raise BadInput(f"{self.path}: chunk at offset {idx.chunk_start_offset}: "
                                   f"message record at byte {body - 9} is too short")
                cid, seq, t, pub = msg_head(records, body)
                if cid in channel_ids and lo <= t <= hi:
                    if t < last:
                        ordered = False
                    last = t
                    append((t, pub, seq, cid, records[body + 22:pos]))
        return out, ordered

    def message_offsets(self, idx, channel_ids) -> tuple[bytes, np.ndarray, np.ndarray]:
        """(records, record offsets, record lengths) of the chunk's messages on
        `channel_ids`, in file order; record lengths checked (for bulk readers: read_frame).

        The usual chunk, records of one size back to back after a few schema and channel
        records, is checked with numpy in one go instead of record by record."""
        records = self.chunk_records(idx)
        offs: list[int] = []
        lens: list[int] = []
        pos, n = 0, len(records)
        rec_head, u16 = _RECORD_HEAD.unpack_from, _U16.unpack_from
        tried = False
        while pos < n:
            if pos + 9 > n:
                raise BadInput(f"{self.path}: chunk at offset {idx.chunk_start_offset}: a "
                               f"record at byte {pos} is cut off; the chunk is damaged")
            op, length = rec_head(records, pos)
            nxt = pos + 9 + length
            if nxt > n or (op == _OP_MESSAGE and length < 22):
                raise BadInput(f"{self.path}: chunk at offset {idx.chunk_start_offset}: the "
                               f"record at byte {pos} runs past the chunk's end; "
                               "the chunk is damaged")
            if op == _OP_MESSAGE and not tried:
                tried = True
                uniform = _uniform_messages(records, pos, 9 + length)
                if uniform is not None:  # the rest of the chunk: vectorized
                    starts, cids = uniform
                    mine = starts[np.isin(cids, np.fromiter(channel_ids, np.int64))]
                    return (records, np.concatenate([np.asarray(offs, np.int64), mine]),
                            np.concatenate([np.asarray(lens, np.int64),
                                            np.full(len(mine), length, np.int64)]))
            if op == _OP_MESSAGE and u16(records, pos + 9)[0] in channel_ids:
                offs.append(pos)
                lens.append(length)
            pos = nxt
        return records, np.asarray(offs, np.int64), np.asarray(lens, np.int64)

    def _chunks(self, channel_ids, start_ns, end_ns) -> list:
        out = []
        for idx in self._summary.chunk_indexes:
            if start_ns is not None and idx.message_end_time < start_ns:
                continue
            if end_ns is not None and idx.message_start_time > end_ns:
                continue
            if idx.message_index_offsets and not channel_ids & idx.message_index_offsets.keys():
                continue
            out.append(idx)
        out.sort(key=lambda i: (i.message_start_time, i.chunk_start_offset))
        return out

    def _iter_chunked(self, channel_ids: set[int], start_ns, end_ns):
        """Messages of chunked files in log-time order (ties: file order), one group of
        chunks whose time ranges overlap at a time."""
        chunks = self._chunks(channel_ids, start_ns, end_ns)
        channels = self._summary.channels
        k = 0
        while k < len(chunks):
            group = [chunks[k]]
            hi = chunks[k].message_end_time
            k += 1
            while k < len(chunks) and chunks[k].message_start_time <= hi:
                group.append(chunks[k])
                hi = max(hi, chunks[k].message_end_time)
                k += 1
            if len(group) == 1:
                items, ordered = self.scan_chunk(group[0], channel_ids, start_ns, end_ns)
                if not ordered:
                    items.sort(key=lambda m: m[0])
            else:
                group.sort(key=lambda i: i.chunk_start_offset)
                items = []
                for idx in group:
                    items += self.scan_chunk(idx, channel_ids, start_ns, end_ns)[0]
                items.sort(key=lambda m: m[0])  # stable: file order breaks ties
            for t, pub, seq, cid, data in items:
                yield channels[cid], McapMessage(channel_id=cid, sequence=seq, log_time=t,
                                                 publish_time=pub, data=data)

    def _count_chunk(self, idx) -> tuple[dict[int, int], int | None, int | None]:
        records, offs, _ = self.message_offsets(idx, set(self._summary.channels))
        if not len(offs):
            return {}, None, None
        buf = np.frombuffer(records, np.uint8)
        cids = np.ascontiguousarray(buf[offs[:, None] + np.arange(9, 11)]).view("<u2").ravel()
        times = np.ascontiguousarray(buf[offs[:, None] + np.arange(15, 23)]).view("<u8").ravel()
        ids, n = np.unique(cids, return_counts=True)
        return ({int(i): int(k) for i, k in zip(ids, n)}, int(times.min()), int(times.max()))
