"""Schema registry: ROS 2 `.msg` files under `schemas/` -> parsed types and MCAP definitions.

A type is named `pkg/msg/Type` (as ROS 2 spells it); `pkg/Type` is accepted everywhere.
`definition_text(name)` gives the full `ros2msg` text MCAP stores: the type's own text,
then every dependency once, each after a line of 80 `=` and `MSG: pkg/Type`, as ROS 2's
rosbag2 writes it.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from cbtools.errors import BadInput

PRIMITIVE_SIZES = {
    "bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1,
    "int16": 2, "uint16": 2, "int32": 4, "uint32": 4, "float32": 4,
    "int64": 8, "uint64": 8, "float64": 8,
}
STRING_TYPES = ("string", "wstring")
SEPARATOR = "=" * 80

_FIELD_RE = re.compile(
    r"^(?P<type>[A-Za-z_][\w/]*(?:<=\d+)?)(?P<arr>\[(?P<bound><=)?(?P<n>\d*)\])?\s+"
    r"(?P<name>[A-Za-z_]\w*)(?P<rest>.*)$"
)
_STRING_BOUND_RE = re.compile(r"^(w?string)<=\d+$")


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


def full_name(name: str, package: str | None = None) -> str:
    """'geometry_msgs/Pose' or 'geometry_msgs/msg/Pose' or 'Pose' (in package) -> full name."""
    parts = name.split("/")
    if len(parts) == 3:
        return name
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    if name == "Header":
        return "std_msgs/msg/Header"
    if package is None:
        raise BadInput(f"message type '{name}' needs a package (pkg/msg/Type)")
    return f"{package}/msg/{name}"


def short_name(name: str) -> str:
    parts = name.split("/")
    return f"{parts[0]}/{parts[-1]}"


def parse_msg(name: str, text: str) -> MsgType:
    """Parse ROS 2 .msg text; constants (`TYPE NAME=VALUE`) are not fields and are skipped."""
    package = name.split("/")[0]
    fields = []
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        match = _FIELD_RE.match(line)
        if match is None:
            raise BadInput(f"schema {name}, line {lineno}: cannot parse '{raw.strip()}'")
        rest = match["rest"].strip()
        if rest.startswith("="):
            continue  # a constant
        ftype = match["type"]
        bounded = _STRING_BOUND_RE.match(ftype)
        if bounded:
            ftype = bounded.group(1)
        if ftype == "time":
            ftype = "builtin_interfaces/msg/Time"
        elif ftype == "duration":
            ftype = "builtin_interfaces/msg/Duration"
        elif ftype not in PRIMITIVE_SIZES and ftype not in STRING_TYPES:
            ftype = full_name(ftype, package)
        array, length = None, 0
        if match["arr"] is not None:
            if match["n"] and not match["bound"]:
                array, length = "fixed", int(match["n"])
            else:
                array = "seq"
        fields.append(Field(match["name"], ftype, array, length, rest or None))
    return MsgType(name, tuple(fields), text)


def schema_dirs() -> list[Path]:
    """Where .msg files are looked up: $CBTOOLS_SCHEMA_PATH, the repo's schemas/, the wheel's."""
    dirs = [Path(p) for p in os.environ.get("CBTOOLS_SCHEMA_PATH", "").split(os.pathsep) if p]
    here = Path(__file__).resolve().parent.parent
    dirs += [here.parent / "schemas", here / "_schemas"]
    return [d for d in dirs if d.is_dir()]


class SchemaRegistry:
    """Every type under the schema directories, parsed on first use."""

    def __init__(self, dirs: list[Path] | None = None):
        self._files: dict[str, Path] = {}
        for d in reversed(dirs if dirs is not None else schema_dirs()):
            for path in d.glob("*/msg/*.msg"):
                self._files[f"{path.parent.parent.name}/msg/{path.stem}"] = path
        self._types: dict[str, MsgType] = {}
        self._extra: dict[str, str] = {}

    def names(self) -> list[str]:
        return sorted(set(self._files) | set(self._extra))

    def add(self, name: str, text: str) -> None:
        """Register a type from text (e.g. a definition read back from a log)."""
        self._extra[full_name(name)] = text
        self._types.pop(full_name(name), None)

    def get(self, name: str) -> MsgType:
        name = full_name(name)
        if name not in self._types:
            if name in self._extra:
                text = self._extra[name]
            elif name in self._files:
                text = self._files[name].read_text()
            else:
                raise BadInput(
                    f"unknown message type '{name}': add schemas/{name}.msg "
                    f"(known: {', '.join(self.names())})"
                )
            self._types[name] = parse_msg(name, text)
        return self._types[name]

    def dependencies(self, name: str) -> list[str]:
        """Every nested type of `name`, depth first, each once."""
        seen: list[str] = []

        def visit(n: str) -> None:
            for f in self.get(n).fields:
                if f.is_message and f.type not in seen:
                    seen.append(f.type)
                    visit(f.type)

        visit(full_name(name))
        return seen

    def definition_text(self, name: str) -> str:
        """The full ros2msg definition with dependencies appended, as stored in MCAP."""
        parts = [self.get(name).text.strip()]
        for dep in self.dependencies(name):
            parts.append(f"{SEPARATOR}\nMSG: {short_name(dep)}\n{self.get(dep).text.strip()}")
        return "\n".join(parts) + "\n"


def registry_from_definition(name: str, text: str) -> SchemaRegistry:
    """A registry holding the types of one MCAP schema record (its text and its MSG: parts)."""
    reg = SchemaRegistry(dirs=[])
    current, chunk = full_name(name), []
    for line in text.splitlines():
        if re.match(r"^={3,}\s*$", line):
            reg.add(current, "\n".join(chunk))
            current, chunk = None, []
            continue
        msg = re.match(r"^MSG:\s+(\S+)\s*$", line)
        if msg and current is None:
            current = full_name(msg.group(1))
            continue
        chunk.append(line)
    if current is not None:
        reg.add(current, "\n".join(chunk))
    return reg


@lru_cache(maxsize=1)
def default_registry() -> SchemaRegistry:
    return SchemaRegistry()
