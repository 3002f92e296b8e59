"""Schema registry: ROS 2 `.msg` files under `schemas/` -> parsed types and MCAP definitions.

`definition_text(name)` gives the full `ros2msg` text MCAP stores: the type's own text,
then every dependency once, each after a line of 80 `=` and `MSG: pkg/Type`, as ROS 2's
rosbag2 writes it; `registry_from_definition` holds the types of such a text read back from
a log. Each type's text is parsed and checked by msgdef.py; `SchemaRegistry.check` checks
what a type uses as a whole (defined, acyclic, within `cbtools.log.limits`).
"""

from __future__ import annotations

import os
import re
from functools import lru_cache
from pathlib import Path

from cbtools.errors import BadInput
from cbtools.log import limits
from cbtools.log.msgdef import (
    NAMESPACES,
    Field,
    MsgType,
    full_name,
    is_type_name,
    parse_msg,
    quote,
    short_name,
)

SEPARATOR = "=" * 80


def schema_dirs() -> list[Path]:
    """Where .msg files are looked up: $CBTOOLS_SCHEMA_PATH, the repo's schemas/, the wheel's."""
    dirs = [Path(p) for p in os.environ.get("CBTOOLS_SCHEMA_PATH", "").split(os.pathsep) if p]
    here = Path(__file__).resolve().parent.parent
    dirs += [here.parent / "schemas", here / "_schemas"]
    return [d for d in dirs if d.is_dir()]


class SchemaRegistry:
    """Every type under the schema directories, parsed on first use."""

    def __init__(self, dirs: list[Path] | None = None, *, origin: str | None = None):
        self._files: dict[str, Path] = {}
        for d in reversed(dirs if dirs is not None else schema_dirs()):
            for path in d.glob("*/msg/*.msg"):
                name = f"{path.parent.parent.name}/msg/{path.stem}"
                if is_type_name(name):
                    self._files[name] = path
        self._types: dict[str, MsgType] = {}
        self._extra: dict[str, str] = {}
        self._checked: set[str] = set()
        self.origin = origin
        """Set for a registry read from one schema record: the schema it came from."""

    def names(self) -> list[str]:
        return sorted(set(self._files) | set(self._extra))

    def add(self, name: str, text: str) -> None:
        """Register a type from text (e.g. a definition read back from a log)."""
        name = full_name(name)
        self._extra[name] = text
        self._types.pop(name, None)
        self._checked.clear()

    def _resolve(self, name: str) -> str:
        """A registry from one schema record finds `pkg/msg/T` under `pkg/action/T` too."""
        if name in self._extra or name in self._files or self.origin is None:
            return name
        pkg, _, typ = name.split("/")
        for ns in NAMESPACES:
            if f"{pkg}/{ns}/{typ}" in self._extra:
                return f"{pkg}/{ns}/{typ}"
        return name

    def get(self, name: str) -> MsgType:
        name = self._resolve(full_name(name))
        if name not in self._types:
            if name in self._extra:
                text = self._extra[name]
            elif name in self._files:
                text = self._files[name].read_text()
            elif self.origin is not None:
                raise BadInput(f"schema {self.origin} uses {name}, which its definition "
                               "does not include (no 'MSG: " + short_name(name) + "' section)")
            else:
                raise BadInput(
                    f"unknown message type '{name}': add schemas/{name}.msg "
                    f"(known: {', '.join(self.names())})"
                )
            self._types[name] = parse_msg(name, text)
        return self._types[name]

    def field_type(self, f: Field) -> str:
        """The registry's full name of a message field's type (after namespace lookup)."""
        return self._resolve(f.type)

    def check(self, name: str) -> None:
        """BadInput unless `name` and everything it uses are defined, acyclic and within
        `cbtools.log.limits` (nesting depth, size of the generated codec). Run before a codec
        is generated; cached."""
        root = full_name(name)
        if root in self._checked:
            return
        origin = self.origin or root
        flat: dict[str, int] = {}
        own_function: set[str] = {self._resolve(root)}
        done: set[str] = set()

        def visit(t: str, path: list[str]) -> int:
            """Leaf count of `t` with nested scalar messages inlined; checks as it goes."""
            if t in flat:
                return flat[t]
            if t in path:
                cycle = " -> ".join(short_name(p) for p in path[path.index(t):] + [t])
                raise BadInput(f"schema {origin} is recursive: {cycle} "
                               "(a message type cannot contain itself)")
            if len(path) >= limits.MAX_NESTING_DEPTH:
                raise BadInput(f"schema {origin} nests message types more than "
                               f"{limits.MAX_NESTING_DEPTH} deep (limits.MAX_NESTING_DEPTH)")
            path.append(t)
            n = 0
            fields = self.get(t).fields
            for f in fields:
                if f.is_message:
                    sub = self._resolve(f.type)
                    k = visit(sub, path)
                    if f.array is None:
                        n += k
                    else:
                        own_function.add(sub)
                        n += 1
                else:
                    n += 1
                if n > limits.MAX_FLAT_FIELDS:
                    break
            path.pop()
            flat[t] = max(n, 1)
            if flat[t] > limits.MAX_FLAT_FIELDS:
                raise BadInput(f"schema {origin}: {short_name(t)} expands to more than "
                               f"{limits.MAX_FLAT_FIELDS} fields (limits.MAX_FLAT_FIELDS)")
            done.add(t)
            return flat[t]

        visit(self._resolve(root), [])
        total = sum(flat[t] for t in own_function)
        if total > limits.MAX_FLAT_FIELDS:
            raise BadInput(f"schema {origin}: its codec would have more than "
                           f"{limits.MAX_FLAT_FIELDS} fields (limits.MAX_FLAT_FIELDS)")
        if len(done) > limits.MAX_SCHEMA_TYPES:
            raise BadInput(f"schema {origin} uses more than {limits.MAX_SCHEMA_TYPES} "
                           "message types (limits.MAX_SCHEMA_TYPES)")
        self._checked.add(root)

    def layout(self, name: str) -> tuple:
        """The wire layout of a type: nested (field name, type or layout, array, length)
        tuples; two definitions with the same layout decode the same bytes the same way."""
        self.check(name)

        def walk(t: str) -> tuple:
            return tuple((f.name, walk(self._resolve(f.type)) if f.is_message else f.type,
                          f.array, f.length) for f in self.get(t).fields)

        return walk(self._resolve(full_name(name)))

    def dependencies(self, name: str) -> list[str]:
        """Every nested type of `name`, depth first, each once."""
        self.check(name)
        seen: list[str] = []

        def visit(n: str) -> None:
            for f in self.get(n).fields:
                t = self._resolve(f.type) if f.is_message else None
                if t is not None and t not in seen:
                    seen.append(t)
                    visit(t)

        visit(self._resolve(full_name(name)))
        return seen

    def definition_text(self, name: str) -> str:
        """The full ros2msg definition with dependencies appended, as stored in MCAP."""
        parts = [self.get(name).text.strip()]
        for dep in self.dependencies(name):
            parts.append(f"{SEPARATOR}\nMSG: {short_name(dep)}\n{self.get(dep).text.strip()}")
        return "\n".join(parts) + "\n"


_SEPARATOR_RE = re.compile(r"={3,}\s*")
_MSG_RE = re.compile(r"MSG:\s+(\S+)\s*")


def registry_from_definition(name: str, text: str | bytes) -> SchemaRegistry:
    """A registry holding the types of one MCAP schema record (its text and its MSG: parts).

    BadInput (naming the schema) for a name that is not a type name, text that is not
    UTF-8, too long, or has more sections than `limits.MAX_SCHEMA_TYPES`; the sections
    themselves are parsed and checked by `get`/`check` when a codec asks for them."""
    root = full_name(name)
    if isinstance(text, (bytes, bytearray, memoryview)):
        if len(text) > limits.MAX_SCHEMA_BYTES:
            raise BadInput(f"schema {root}: definition is {len(text)} bytes, more than "
                           f"{limits.MAX_SCHEMA_BYTES} (limits.MAX_SCHEMA_BYTES)")
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError:
            raise BadInput(f"schema {root}: definition is not UTF-8 text") from None
    if len(text) > limits.MAX_SCHEMA_BYTES:
        raise BadInput(f"schema {root}: definition is longer than "
                       f"{limits.MAX_SCHEMA_BYTES} bytes (limits.MAX_SCHEMA_BYTES)")
    reg = SchemaRegistry(dirs=[], origin=root)
    current, chunk, sections = root, [], 1
    for line in text.splitlines():
        if _SEPARATOR_RE.fullmatch(line):
            if current is not None:
                reg.add(current, "\n".join(chunk))
            current, chunk = None, []
            continue
        msg = _MSG_RE.fullmatch(line)
        if msg and current is None:
            try:
                current = full_name(msg.group(1))
            except BadInput:
                raise BadInput(f"schema {root}: section {quote(line)} does not name a "
                               "ROS 2 message type") from None
            sections += 1
            if sections > limits.MAX_SCHEMA_TYPES:
                raise BadInput(f"schema {root} holds more than {limits.MAX_SCHEMA_TYPES} "
                               "message types (limits.MAX_SCHEMA_TYPES)")
            continue
        chunk.append(line)
    if current is not None:
        reg.add(current, "\n".join(chunk))
    return reg


@lru_cache(maxsize=1)
def default_registry() -> SchemaRegistry:
    return SchemaRegistry()
