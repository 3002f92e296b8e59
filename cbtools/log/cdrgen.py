"""The source generator of the CDR codecs (`cdr.Codec`): one encoder and one decoder per type.

Why generated code instead of `mcap_ros2`'s interpreter: consecutive scalars, also across
nested messages (a Pose is 7 doubles), are packed with one precomputed `struct.Struct` per
alignment phase, and numeric arrays go through numpy. That is what makes the writer and the
iterator faster than the plain `mcap_ros2` loop (benchmarks/bench_log.py).

Safety: definitions come from logs, so nothing in the generated source is taken from them
but field names, and those only after `SchemaRegistry.check` and the ROS 2 grammar in
msgdef.py (plain ASCII identifiers, no keywords), checked once more here before use. Every
other symbol is a counter (`_d3`, `_C2`, `_S5`), defaults and messages are values in the
namespace, not literals in the source. Counts read from a payload are compared with the bytes
left (and `limits.MAX_OBJECT_ELEMENTS`) before anything is allocated.
"""

from __future__ import annotations

import keyword
import struct

import numpy as np

from cbtools.errors import BadInput
from cbtools.log import limits
from cbtools.log.message import Message, _as_dict, _count, _short
from cbtools.log.msgdef import PRIMITIVE_SIZES, Field, parse_default
from cbtools.log.schema import SchemaRegistry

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


def _phase_structs(fmts: list[str], order: str = "<") -> tuple[struct.Struct, ...]:
    """One Struct per start phase (offset mod 8) with the alignment padding built in."""
    out = []
    for phase in range(8):
        spec, off = order, phase
        for f in fmts:
            size = struct.calcsize("<" + f)
            pad = -off % size
            spec += "x" * pad + f
            off += pad + size
        out.append(struct.Struct(spec))
    return tuple(out)


def _default_literal(field: Field):
    """The number a missing scalar field encodes as (its .msg default, else 0)."""
    return parse_default(field)


def _ident(name: str) -> str:
    """A field name about to be written into generated source: a plain identifier or a bug."""
    if not (name.isascii() and name.isidentifier() and not keyword.iskeyword(name)
            and not name.startswith("_")):
        raise BadInput(f"field name {name!r} is not a valid identifier")
    return name


class _Gen:
    """Emits Python source for the encoder and decoder of one type and its dependencies,
    in one byte order ('<' or '>'). `classes` is shared between byte orders."""

    def __init__(self, registry: SchemaRegistry, order: str = "<", classes: dict | None = None):
        self.reg = registry
        self.order = order
        self.ns: dict = {"np": np, "_ZEROS": _ZEROS, "_U": struct.Struct(order + "I"),
                         "_as_dict": _as_dict, "struct": struct, "BadInput": BadInput,
                         "_short": _short, "_count": _count, "_MAXOBJ": limits.MAX_OBJECT_ELEMENTS}
        self.classes = classes if classes is not None else {}
        self.enc_names: dict[str, str] = {}
        self.dec_names: dict[str, str] = {}
        self.counter = 0

    def _sym(self, prefix: str) -> str:
        self.counter += 1
        return f"{prefix}{self.counter}"

    def _const(self, value) -> str:
        sym = self._sym("_K")
        self.ns[sym] = value
        return sym

    def _dtype(self, ptype: str) -> str:
        dt = _DTYPE[ptype]
        return dt if self.order == "<" else dt.replace("<", ">")

    # ---------------------------------------------------------------- encoder
    def encoder(self, type_name: str) -> str:
        type_name = self.reg.get(type_name).name
        if type_name in self.enc_names:
            return self.enc_names[type_name]
        fname = self.enc_names[type_name] = self._sym("_e")
        lines = [f"def {fname}(b, m):", "    if m.__class__ is not dict: m = _as_dict(m)"]
        run: list[tuple[str, str]] = []

        def flush():
            if not run:
                return
            sym = self._const(_phase_structs([_FMT[t] for _, t in run], self.order))
            args = ", ".join(expr for expr, _ in run)
            lines.append(f"    b += {sym}[(len(b) - 4) & 7].pack({args})")
            run.clear()

        def emit(mtype: str, var: str):
            fields = self.reg.get(mtype).fields
            if not fields:  # ROS 2 pads an empty struct with one byte
                run.append(("0", "uint8"))
            for f in fields:
                get = f"{var}.get({_ident(f.name)!r})"
                if f.array is None and f.is_primitive:
                    dflt = self._const(_default_literal(f))
                    v = self._sym("v")
                    lines.append(f"    {v} = {get}")
                    lines.append(f"    if {v} is None: {v} = {dflt}")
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
            lines.append("    b += _U.pack(len(e) + 1); b += e; b += b'\\x00'")
            return
        if f.array == "fixed":  # missing: the ROS default, N zeros / empty strings / defaults
            empty = "" if f.is_string else {} if f.is_message else 0
            lines.append(f"    if {v} is None: {v} = {self._const((empty,) * int(f.length))}")
        else:
            lines.append(f"    if {v} is None: {v} = ()")
        lines.append(f"    n = len({v})")
        if f.array == "fixed":
            msg = self._const(f"field {_ident(f.name)}: expected {int(f.length)} elements, got %d")
            lines.append(f"    if n != {int(f.length)}: raise BadInput({msg} % n)")
        else:
            lines.append("    b += _ZEROS[:-(len(b) - 4) & 3]; b += _U.pack(n)")
        if f.is_primitive:
            size = PRIMITIVE_SIZES[f.type]
            dt = self._dtype(f.type)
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
            lines.append("        b += _U.pack(len(e) + 1); b += e; b += b'\\x00'")
        else:
            sub = self.encoder(f.type)
            lines.append(f"    for x in {v}: {sub}(b, x)")

    # ---------------------------------------------------------------- decoder
    def decoder(self, type_name: str) -> str:
        """def _dN(buf, o) -> (obj, o)."""
        type_name = self.reg.get(type_name).name
        if type_name in self.dec_names:
            return self.dec_names[type_name]
        fname = self.dec_names[type_name] = self._sym("_d")
        lines = [f"def {fname}(buf, o):", "    L = len(buf)"]
        run: list[tuple[str, str]] = []

        def flush():
            if not run:
                return
            sym = self._const(_phase_structs([_FMT[t] for _, t in run], self.order))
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
            lines += ["    o += -(o - 4) & 3", "    n = _U.unpack_from(buf, o)[0]; o += 4",
                      "    if n > L - o: raise _short('string length', n, L - o)",
                      f"    {v} = buf[o:o + n - 1].decode() if n > 1 else ''", "    o += n"]
            return v
        if f.array == "fixed":
            lines.append(f"    n = {int(f.length)}")
        else:
            lines += ["    o += -(o - 4) & 3", "    n = _U.unpack_from(buf, o)[0]; o += 4"]
        if f.is_primitive:
            size = PRIMITIVE_SIZES[f.type]
            if size > 1:
                lines.append(f"    if n: o += -(o - 4) & {size - 1}")
            if f.type in ("uint8", "byte", "char"):  # (np.frombuffer checks the others)
                lines.append("    if n > L - o: raise _short('byte array count', n, L - o)")
                lines.append(f"    {v} = buf[o:o + n]; o += n")
            else:
                dt = self._dtype(f.type) if f.type != "bool" else "u1"
                if not dt.startswith(">"):
                    lines.append(f"    {v} = np.frombuffer(buf, '{dt}', n, o).copy(); o += {size} * n")
                else:  # to native byte order
                    lines.append(f"    {v} = np.frombuffer(buf, '{dt}', n, o).astype('{dt[1:]}');"
                                 f" o += {size} * n")
                if f.type == "bool":
                    lines.append(f"    {v} = {v}.astype(bool)")
        else:
            lines.append("    if n > L - o or n > _MAXOBJ: raise _count(n, L - o)")
            if f.is_string:
                lines += [f"    {v} = []", "    for _ in range(n):",
                          "        o += -(o - 4) & 3", "        k = _U.unpack_from(buf, o)[0]; o += 4",
                          "        if k > L - o: raise _short('string length', k, L - o)",
                          f"        {v}.append(buf[o:o + k - 1].decode() if k > 1 else '')",
                          "        o += k"]
            else:
                sub = self.decoder(f.type)
                lines += [f"    {v} = []", "    for _ in range(n):",
                          f"        x, o = {sub}(buf, o)", f"        {v}.append(x)"]
        return v

    def message_class(self, type_name: str) -> str:
        mt = self.reg.get(type_name)
        cls = self.classes.get(mt.name)
        if cls is None:
            names = tuple(_ident(f.name) for f in mt.fields)
            params = [f"_{i}" for i in range(len(names))]
            init = ["def __init__(self" + "".join(", " + p for p in params) + "):"]
            init += [f"    self.{n} = {p}" for n, p in zip(names, params)] or ["    pass"]
            scope: dict = {}
            exec("\n".join(init), scope)  # noqa: S102 - checked identifiers and counters only
            cls = self.classes[mt.name] = type(
                mt.name.split("/")[-1], (Message,),
                {"__slots__": names, "__init__": scope["__init__"], "_type": mt.name})
        return self._const(cls)

    def ns_src(self, lines: list[str]) -> None:
        exec("\n".join(lines), self.ns)  # noqa: S102 - counters, constants, checked field names
