"""Decoded messages, and what the generated CDR code (cdrgen.py) calls when it runs.

`Message` is the base class of every message type a codec generates: attribute access,
equality, `to_dict()`. `_as_dict` turns an encoder's input into a dict; `_short` and
`_count` are the errors a decoder raises for a length or count larger than what is left
of the payload (or than `limits.MAX_OBJECT_ELEMENTS`).
"""

from __future__ import annotations

import numpy as np

from cbtools.errors import BadInput
from cbtools.log import limits


class Message:
    """Base of decoded messages: attribute access, equality, `to_dict()`."""

    __slots__ = ()
    _type = ""
    __hash__ = None  # mutable and compared by value: unhashable, as defining __eq__ alone already made it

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


def _short(what: str, n: int, left: int) -> ValueError:
    return ValueError(f"{what} of {n} exceeds the {max(left, 0)} bytes left")


def _count(n: int, left: int) -> ValueError:
    if n > limits.MAX_OBJECT_ELEMENTS:
        return ValueError(f"an array of {n} strings or messages is longer than "
                          f"{limits.MAX_OBJECT_ELEMENTS} (limits.MAX_OBJECT_ELEMENTS)")
    return _short("array count", n, left)
