"""CDR (XCDR1, little endian) codecs generated per message type.

ROS 2 messages on the wire: a 4-byte encapsulation header (00 01 00 00), then the fields in
order, each primitive aligned to its size relative to the end of the header; strings as a
uint32 length (with the NUL) + bytes + NUL; sequences as a uint32 count + elements; fixed
arrays without the count. Byte-for-byte the same as `mcap_ros2` (tests compare both ways).

Why generated code instead of `mcap_ros2`'s interpreter: consecutive scalars, also across
nested messages (a Pose is 7 doubles), are packed with one precomputed `struct.Struct` per
alignment phase, and numeric arrays go through numpy. That is what makes the writer and the
iterator faster than the plain `mcap_ros2` loop (benchmarks/bench_log.py).
"""

from __future__ import annotations

import struct
from functools import lru_cache

import numpy as np

from cbtools.errors import BadInput
from cbtools.log.schema import PRIMITIVE_SIZES, Field, SchemaRegistry

ENCAPSULATION = b"\x00\x01\x00\x00"
_FMT = {
    "bool": "B", "byte": "B", "char": "B", "int8": "b", "uint8": "B",
    "int16": "h", "uint16": "H", "int32": "i", "uint32": "I", "float32": "f",
    "int64": "q", "uint64": "Q", "float64": "d",
}
_DTYPE = {
    "bool": "u1", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1",
    "int16": "<i2", "uint16": "<u2", "int32": "<i4", "uint32": "<u4", "float32": "<f4",
    "int64": "<i8", "uint64": "<u8", "float64": "<f8",
}
_ZEROS = bytes(8)
_U32 = struct.Struct("<I")


class Message:
    """Base of decoded messages: attribute access, equality, `to_dict()`."""

    __slots__ = ()
    _type = ""

    def to_dict(self) -> dict:
        out = {}
        for name in self.__slots__:
            value = getattr(self, name)
            if isinstance(value, Message):
                value = value.to_dict()
            elif isinstance(value, list) and value and isinstance(value[0], Message):
                value = [v.to_dict() for v in value]
            out[name] = value
        return out

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        for name in self.__slots__:
            a, b = getattr(self, name), getattr(other, name)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                if not np.array_equal(np.asarray(a), np.asarray(b)):
                    return False
            elif a != b:
                return False
        return True

    def __repr__(self):
        inner = ", ".join(f"{n}={getattr(self, n)!r}" for n in self.__slots__)
        return f"{self._type}({inner})"


def _phase_structs(fmts: list[str]) -> tuple[struct.Struct, ...]:
    """One Struct per start phase (offset mod 8) with the alignment padding built in."""
    out = []
    for phase in range(8):
        spec, off = "<", phase
        for f in fmts:
            size = struct.calcsize("<" + f)
            pad = -off % size
            spec += "x" * pad + f
            off += pad + size
        out.append(struct.Struct(spec))
    return tuple(out)


def _default_literal(field: Field):
    if field.default is None or field.array is not None:
        return 0.0 if field.type in ("float32", "float64") else 0
    text = field.default.strip()
    if field.type in ("float32", "float64"):
        return float(text)
    if field.type == "bool":
        return 1 if text.lower() in ("true", "1") else 0
    return int(text, 0)


def _as_dict(m) -> dict:
    if m is None:
        return {}
    if isinstance(m, dict):
        return m
    if isinstance(m, Message):
        return {n: getattr(m, n) for n in m.__slots__}
    if hasattr(m, "__dict__"):
        return vars(m)
    raise BadInput(f"expected a message (dict), got {type(m).__name__}")


class _Gen:
    """Emits Python source for the encoder and decoder of one type and its dependencies."""

    def __init__(self, registry: SchemaRegistry):
        self.reg = registry
        self.ns: dict = {"np": np, "_ZEROS": _ZEROS, "_U32": _U32, "_as_dict": _as_dict,
                         "struct": struct, "BadInput": BadInput}
        self.done_enc: set[str] = set()
        self.done_dec: set[str] = set()
        self.counter = 0

    def _sym(self, prefix: str) -> str:
        self.counter += 1
        return f"{prefix}{self.counter}"

    @staticmethod
    def fn_name(kind: str, type_name: str) -> str:
        return f"_{kind}_" + type_name.replace("/", "__")

    # ---------------------------------------------------------------- encoder
    def encoder(self, type_name: str) -> str:
        fname = self.fn_name("enc", type_name)
        if type_name in self.done_enc:
            return fname
        self.done_enc.add(type_name)
        lines = [f"def {fname}(b, m):", "    if m.__class__ is not dict: m = _as_dict(m)"]
        run: list[tuple[str, str]] = []

        def flush():
            if not run:
                return
            sym = self._sym("_S")
            self.ns[sym] = _phase_structs([_FMT[t] for _, t in run])
            args = ", ".join(expr for expr, _ in run)
            lines.append(f"    b += {sym}[(len(b) - 4) & 7].pack({args})")
            run.clear()

        def emit(mtype: str, var: str):
            fields = self.reg.get(mtype).fields
            if not fields:  # ROS 2 pads an empty struct with one byte
                run.append(("0", "uint8"))
            for f in fields:
                get = f"{var}.get({f.name!r})"
                if f.array is None and f.is_primitive:
                    dflt = _default_literal(f)
                    v = self._sym("v")
                    lines.append(f"    {v} = {get}")
                    lines.append(f"    if {v} is None: {v} = {dflt!r}")
                    run.append((v, f.type))
                elif f.array is None and f.is_message:
                    sub = self._sym("m")
                    lines.append(f"    {sub} = {get}")
                    lines.append(f"    {sub} = {sub} if {sub}.__class__ is dict else _as_dict({sub})")
                    emit(f.type, sub)
                else:
                    flush()
                    self._emit_enc_complex(lines, f, get)

        emit(type_name, "m")
        flush()
        self.ns_src(lines)
        return fname

    def _emit_enc_complex(self, lines: list[str], f: Field, get: str):
        v = self._sym("v")
        lines.append(f"    {v} = {get}")
        if f.array is None:  # string
            lines.append(f"    if {v} is None: {v} = ''")
            lines.append(f"    e = {v}.encode()")
            lines.append("    b += _ZEROS[:-(len(b) - 4) & 3]")
            lines.append("    b += _U32.pack(len(e) + 1); b += e; b += b'\\x00'")
            return
        lines.append(f"    if {v} is None: {v} = ()")
        lines.append(f"    n = len({v})")
        if f.array == "fixed":
            lines.append(f"    if n != {f.length}: raise BadInput("
                         f"'field {f.name}: expected {f.length} elements, got %d' % n)")
        else:
            lines.append("    b += _ZEROS[:-(len(b) - 4) & 3]; b += _U32.pack(n)")
        if f.is_primitive:
            size = PRIMITIVE_SIZES[f.type]
            dt = _DTYPE[f.type]
            lines.append("    if n:")
            if size > 1:
                lines.append(f"        b += _ZEROS[:-(len(b) - 4) & {size - 1}]")
            if f.type in ("uint8", "byte", "char"):
                lines.append(f"        if isinstance({v}, (bytes, bytearray, memoryview)): b += {v}")
                lines.append(f"        else: b += np.asarray({v}, dtype='{dt}').tobytes()")
            else:
                lines.append(f"        b += np.asarray({v}, dtype='{dt}').tobytes()")
        elif f.is_string:
            lines.append(f"    for s in {v}:")
            lines.append("        e = s.encode()")
            lines.append("        b += _ZEROS[:-(len(b) - 4) & 3]")
            lines.append("        b += _U32.pack(len(e) + 1); b += e; b += b'\\x00'")
        else:
            sub = self.encoder(f.type)
            lines.append(f"    for x in {v}: {sub}(b, x)")

    # ---------------------------------------------------------------- decoder
    def decoder(self, type_name: str) -> str:
        """def _dec_T(buf, o) -> (obj, o)."""
        fname = self.fn_name("dec", type_name)
        if type_name in self.done_dec:
            return fname
        self.done_dec.add(type_name)
        lines = [f"def {fname}(buf, o):"]
        run: list[tuple[str, str]] = []

        def flush():
            if not run:
                return
            sym = self._sym("_S")
            self.ns[sym] = _phase_structs([_FMT[t] for _, t in run])
            names = ", ".join(v for v, _ in run) + ("," if len(run) == 1 else "")
            lines.append(f"    s = {sym}[(o - 4) & 7]; {names} = s.unpack_from(buf, o); o += s.size")
            run.clear()

        def emit(mtype: str) -> str:
            """Emit reads for mtype's fields; return the expression that builds it."""
            cls = self.message_class(mtype)
            fields = self.reg.get(mtype).fields
            if not fields:
                run.append((self._sym("_pad"), "uint8"))
            args = []
            for f in fields:
                if f.array is None and f.is_primitive:
                    v = self._sym("v")
                    run.append((v, f.type))
                    args.append(f"bool({v})" if f.type == "bool" else v)
                elif f.array is None and f.is_message:
                    args.append(emit(f.type))
                else:
                    flush()
                    args.append(self._emit_dec_complex(lines, f))
            return f"{cls}({', '.join(args)})"

        expr = emit(type_name)
        flush()
        lines.append(f"    return {expr}, o")
        self.ns_src(lines)
        return fname

    def _emit_dec_complex(self, lines: list[str], f: Field) -> str:
        v = self._sym("v")
        if f.array is None:  # string
            lines += ["    o += -(o - 4) & 3", "    n = _U32.unpack_from(buf, o)[0]; o += 4",
                      f"    {v} = bytes(buf[o:o + n - 1]).decode() if n > 1 else ''", "    o += n"]
            return v
        if f.array == "fixed":
            lines.append(f"    n = {f.length}")
        else:
            lines += ["    o += -(o - 4) & 3", "    n = _U32.unpack_from(buf, o)[0]; o += 4"]
        if f.is_primitive:
            size = PRIMITIVE_SIZES[f.type]
            if size > 1:
                lines.append(f"    if n: o += -(o - 4) & {size - 1}")
            if f.type in ("uint8", "byte", "char"):
                lines.append(f"    {v} = bytes(buf[o:o + n]); o += n")
            else:
                dt = _DTYPE[f.type] if f.type != "bool" else "u1"
                lines.append(f"    {v} = np.frombuffer(buf, '{dt}', n, o).copy(); o += {size} * n")
                if f.type == "bool":
                    lines.append(f"    {v} = {v}.astype(bool)")
        elif f.is_string:
            lines += [f"    {v} = []", "    for _ in range(n):",
                      "        o += -(o - 4) & 3", "        k = _U32.unpack_from(buf, o)[0]; o += 4",
                      f"        {v}.append(bytes(buf[o:o + k - 1]).decode() if k > 1 else '')",
                      "        o += k"]
        else:
            sub = self.decoder(f.type)
            lines += [f"    {v} = []", "    for _ in range(n):",
                      f"        x, o = {sub}(buf, o)", f"        {v}.append(x)"]
        return v

    def message_class(self, type_name: str) -> str:
        sym = "C_" + type_name.replace("/", "__")
        if sym not in self.ns:
            names = tuple(f.name for f in self.reg.get(type_name).fields)
            init = ["def __init__(self, " + ", ".join(names) + "):" if names
                    else "def __init__(self):"]
            init += [f"    self.{n} = {n}" for n in names] or ["    pass"]
            scope: dict = {}
            exec("\n".join(init), scope)  # noqa: S102 - source generated from parsed field names
            self.ns[sym] = type(type_name.split("/")[-1], (Message,),
                                {"__slots__": names, "__init__": scope["__init__"],
                                 "_type": type_name})
        return sym

    def ns_src(self, lines: list[str]) -> None:
        exec("\n".join(lines), self.ns)  # noqa: S102 - generated from the schema registry


class Codec:
    """encode(dict) -> bytes and decode(bytes) -> Message for one type."""

    def __init__(self, type_name: str, registry: SchemaRegistry):
        gen = _Gen(registry)
        enc = gen.ns[gen.encoder(type_name)]
        dec = gen.ns[gen.decoder(type_name)]
        self.type_name = type_name

        def encode(msg) -> bytes:
            b = bytearray(ENCAPSULATION)
            enc(b, msg)
            return bytes(b)

        def decode(data) -> Message:
            if data[:2] != b"\x00\x01":
                raise BadInput(f"{type_name}: only little-endian CDR is supported")
            return dec(data, 4)[0]

        self.encode = encode
        self.decode = decode


@lru_cache(maxsize=256)
def _cached(type_name: str, registry_id: int, registry: SchemaRegistry) -> Codec:
    return Codec(type_name, registry)


def codec_for(type_name: str, registry: SchemaRegistry) -> Codec:
    return _cached(type_name, id(registry), registry)
