"""ROS 2 `.msg` text -> `MsgType`: type names, fields and defaults, checked as they are parsed.

A type is named `pkg/msg/Type` (as ROS 2 spells it); `pkg/Type` is accepted everywhere.
Definitions read back from a log are untrusted: every name is checked against the ROS 2
grammar (rosidl's, with its ROS 1 compatibility relaxations) and every declared size against
`cbtools.log.limits` here, before a codec is generated from it (cdrgen.py turns definitions
into Python source). Anything else is `BadInput` naming the schema and the line.
"""

from __future__ import annotations

import keyword
import re
import struct
from dataclasses import dataclass

from cbtools.errors import BadInput
from cbtools.log import limits

PRIMITIVE_SIZES = {
    "bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1,
    "int16": 2, "uint16": 2, "int32": 4, "uint32": 4, "float32": 4,
    "int64": 8, "uint64": 8, "float64": 8,
}
STRING_TYPES = ("string", "wstring")

_INT_RANGES = {
    "byte": (0, 255), "char": (0, 255), "int8": (-2**7, 2**7 - 1), "uint8": (0, 2**8 - 1),
    "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1),
    "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1),
}

# The ROS 2 grammar (rosidl_adapter), ASCII only. Packages: lower case, digits, underscores
# (rosidl also forbids `__` and a trailing `_`; accepted here, they are harmless). Types: an
# upper-case letter, then letters and digits, plus underscores, which the types rosidl
# generates for services and actions carry (Fibonacci_FeedbackMessage). Fields: rosidl's
# relaxed (ROS 1 compatible) pattern, so upper case too (`D`, `K` in old CameraInfo texts).
# Every one of them is a plain Python identifier; Python keywords are refused on top.
PACKAGE_RE = re.compile(r"[a-z][a-z0-9_]*", re.ASCII)
TYPE_RE = re.compile(r"[A-Z][A-Za-z0-9_]*", re.ASCII)
FIELD_RE = re.compile(r"[A-Za-z][A-Za-z0-9_]*", re.ASCII)
NAMESPACES = ("msg", "srv", "action")

_LINE_RE = re.compile(r"(?P<type>\S+)\s+(?P<name>[^\s=]+)\s*(?P<rest>.*)", re.ASCII | re.DOTALL)
_TYPE_TOKEN_RE = re.compile(
    r"(?P<base>[A-Za-z0-9_/]+)(?:<=(?P<sbound>[0-9]+))?"
    r"(?:\[(?P<bound><=)?(?P<n>[0-9]*)\])?", re.ASCII)
_RESERVED = frozenset({"to_dict"})  # Message's own attributes


def quote(text: object, limit: int = 80) -> str:
    """`'text'` for an error message: one line, control characters escaped, at most `limit`."""
    s = repr(str(text))[1:-1]
    if len(s) > limit:
        s = s[:limit] + "..."
    return f"'{s}'"


@dataclass(frozen=True)
class Field:
    name: str
    type: str
    """Primitive name, 'string', or a full 'pkg/msg/Type'."""
    array: str | None = None
    """None (scalar), 'fixed' or 'seq' (bounded sequences are plain sequences on the wire)."""
    length: int = 0
    """Element count of a fixed array."""
    default: str | None = None

    @property
    def is_primitive(self) -> bool:
        return self.type in PRIMITIVE_SIZES

    @property
    def is_string(self) -> bool:
        return self.type in STRING_TYPES

    @property
    def is_message(self) -> bool:
        return not (self.is_primitive or self.is_string)


@dataclass(frozen=True)
class MsgType:
    name: str
    """Full name, pkg/msg/Type."""
    fields: tuple[Field, ...]
    text: str
    """The .msg text as written."""


def is_type_name(name: str) -> bool:
    """Whether `name` is `pkg/Type` or `pkg/{msg,srv,action}/Type` in the ROS 2 grammar."""
    if not isinstance(name, str) or len(name) > 2 * limits.MAX_NAME_LENGTH + 8:
        return False
    parts = name.split("/")
    if len(parts) == 3 and parts[1] not in NAMESPACES:
        return False
    if len(parts) not in (2, 3):
        return False
    return bool(PACKAGE_RE.fullmatch(parts[0]) and TYPE_RE.fullmatch(parts[-1])
                and all(len(p) <= limits.MAX_NAME_LENGTH for p in parts))


def full_name(name: str, package: str | None = None) -> str:
    """'geometry_msgs/Pose' or 'geometry_msgs/msg/Pose' or 'Pose' (in package) -> full name.

    BadInput for anything that is not a ROS 2 type name (the check every name that reaches
    a generated codec has passed)."""
    if isinstance(name, str) and "/" not in name:
        if name == "Header":
            return "std_msgs/msg/Header"
        if package is None:
            raise BadInput(f"message type {quote(name)} needs a package (pkg/msg/Type)")
        name = f"{package}/{name}"
    if not is_type_name(name):
        raise BadInput(f"{quote(name)} is not a ROS 2 message type name "
                       "(expected pkg/msg/Type: package [a-z][a-z0-9_]*, Type [A-Z][A-Za-z0-9_]*)")
    parts = name.split("/")
    if len(parts) == 3:
        return name
    return f"{parts[0]}/msg/{parts[1]}"


def short_name(name: str) -> str:
    parts = name.split("/")
    return f"{parts[0]}/{parts[-1]}"


def check_field_name(name: str) -> None:
    if (len(name) > limits.MAX_NAME_LENGTH or not FIELD_RE.fullmatch(name)
            or keyword.iskeyword(name) or name in _RESERVED):
        raise ValueError(f"field name {quote(name)} is not valid "
                         "(expected [A-Za-z][A-Za-z0-9_]*, not a Python keyword)")


def _parse_default(ftype: str, text: str) -> None:
    """ValueError unless `text` is a literal of the numeric/bool type `ftype`."""
    t = text.strip()
    if ftype == "bool":
        if t.lower() not in ("true", "false", "1", "0"):
            raise ValueError(f"default {quote(t)} is not a bool")
        return
    if ftype in ("float32", "float64"):
        if len(t) > 64:
            raise ValueError(f"default {quote(t)} is not a number")
        try:
            struct.pack("<f" if ftype == "float32" else "<d", float(t))
        except (ValueError, OverflowError):
            raise ValueError(f"default {quote(t)} is not a {ftype}") from None
        return
    lo, hi = _INT_RANGES[ftype]
    try:
        value = int(t, 0) if len(t) <= 64 else None
    except ValueError:
        value = None
    if value is None or not lo <= value <= hi:
        raise ValueError(f"default {quote(t)} is not an {ftype}")


def parse_default(field: Field):
    """The default value of a scalar numeric field as a number (0 when it has none)."""
    if field.default is None or field.array is not None or not field.is_primitive:
        return 0.0 if field.type in ("float32", "float64") else 0
    t = field.default.strip()
    if field.type in ("float32", "float64"):
        return float(t)
    if field.type == "bool":
        return 1 if t.lower() in ("true", "1") else 0
    return int(t, 0)


def _field_type(token: str, package: str) -> tuple[str, str | None, int]:
    """'float64[3]' -> ('float64', 'fixed', 3); ValueError naming what is wrong."""
    m = _TYPE_TOKEN_RE.fullmatch(token)
    if m is None:
        raise ValueError(f"type {quote(token)} is not valid")
    base = m["base"]
    if m["sbound"] is not None and base not in STRING_TYPES:
        raise ValueError(f"type {quote(token)} is not valid (only strings take <=N)")
    if base == "time":
        ftype = "builtin_interfaces/msg/Time"
    elif base == "duration":
        ftype = "builtin_interfaces/msg/Duration"
    elif base in PRIMITIVE_SIZES or base in STRING_TYPES:
        ftype = base
    else:
        try:
            ftype = full_name(base, package)
        except BadInput:
            raise ValueError(f"type {quote(token)} is not a ROS 2 type name") from None
    array, length = None, 0
    if token.endswith("]"):
        if m["n"] and not m["bound"]:
            if len(m["n"]) > 12 or int(m["n"]) > limits.MAX_FIXED_ARRAY_LENGTH:
                raise ValueError(f"fixed array {quote(token)} is longer than "
                                 f"{limits.MAX_FIXED_ARRAY_LENGTH} elements")
            array, length = "fixed", int(m["n"])
            if length == 0:
                raise ValueError(f"fixed array {quote(token)} has no elements")
            if length > limits.MAX_OBJECT_ELEMENTS and ftype not in PRIMITIVE_SIZES:
                raise ValueError(f"fixed array {quote(token)} is longer than "
                                 f"{limits.MAX_OBJECT_ELEMENTS} elements "
                                 "(limits.MAX_OBJECT_ELEMENTS)")
        elif m["bound"] and not m["n"]:
            raise ValueError(f"type {quote(token)} is not valid (<= needs a bound)")
        else:
            array = "seq"
    return ftype, array, length


def parse_msg(name: str, text: str) -> MsgType:
    """Parse ROS 2 .msg text; constants (`TYPE NAME=VALUE`) are not fields and are skipped.

    BadInput names the schema and line of anything that is not valid .msg text."""
    name = full_name(name)
    package = name.split("/")[0]
    if not isinstance(text, str):
        raise BadInput(f"schema {name}: definition is not text")
    if len(text) > limits.MAX_SCHEMA_BYTES:
        raise BadInput(f"schema {name}: definition is longer than "
                       f"{limits.MAX_SCHEMA_BYTES} bytes (limits.MAX_SCHEMA_BYTES)")
    fields: list[Field] = []
    names: set[str] = set()
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        try:
            match = _LINE_RE.fullmatch(line)
            if match is None:
                raise ValueError("expected 'TYPE NAME [DEFAULT]' or 'TYPE NAME=VALUE'")
            rest = match["rest"].strip()
            if rest.startswith("="):
                continue  # a constant: not on the wire, never enters a codec
            ftype, array, length = _field_type(match["type"], package)
            fname = match["name"]
            check_field_name(fname)
            if fname in names:
                raise ValueError(f"field {quote(fname)} is declared twice")
            names.add(fname)
            if rest and array is None and ftype in PRIMITIVE_SIZES:
                _parse_default(ftype, rest)
        except ValueError as exc:
            raise BadInput(f"schema {name}, line {lineno}: {exc}: "
                           f"cannot parse {quote(raw.strip())}") from None
        fields.append(Field(fname, ftype, array, length, rest or None))
        if len(fields) > limits.MAX_FIELDS_PER_TYPE:
            raise BadInput(f"schema {name}: more than {limits.MAX_FIELDS_PER_TYPE} fields "
                           "(limits.MAX_FIELDS_PER_TYPE)")
    return MsgType(name, tuple(fields), text)
