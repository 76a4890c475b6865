"""Versioned wire format of every bus message.

A message is an envelope::

    b"ECM" | u8 format | u32 header length (big endian) | JSON header | blob 0 | blob 1 | ...

The JSON header always carries ``kind``, ``v`` (schema version of that kind), ``t`` (capture
time, UTC ns since the epoch), ``seq`` (the source's sequence number) and ``src`` (who sent
it), plus the kind's own fields in ``body`` and the byte length of each binary blob in
``blobs``.  Binary blobs carry compressed masks so they need no base64.

Each message type is a dataclass registered with :func:`message`; :func:`decode` checks the
magic, the kind and the version and raises :class:`DecodeError` with a clear reason (which
subscribers count and log; they never crash on it).

``decode`` raises nothing but :class:`DecodeError`, whatever the bytes (docs/RELIABILITY.md):
the header's size and JSON nesting are bounded (:class:`MessageLimits`), NaN and Infinity
are refused, every number is range-checked, and every field of every kind is checked against
its annotation (``int``, ``float``, ``str``, ``bool``, ``bytes``, ``X | None``, ``list[X]``,
``dict[str, X]``) with the per-field ranges and list caps of the class's ``RANGES`` and
``CAPS``; then the kind's own :meth:`Message.validate` runs.
"""
from __future__ import annotations

import dataclasses
import functools
import json
import math
import re
import struct
import time
import types
import typing
from typing import Any, Callable, ClassVar, TypeVar

import numpy as np

from .config.reliability import MessageLimits

MAGIC = b"ECM"
FORMAT = 1
_HEAD = struct.Struct(">3sBI")
MAX_HEADER = 1 << 20
INT64 = (-(1 << 63), (1 << 63) - 1)
EPOCH_NS = (0, 7_258_118_400 * 10**9)  # times: the epoch .. 2200-01-01 UTC, in ns
DEFAULT_LIMITS = MessageLimits()


class DecodeError(ValueError):
    """A payload is not a valid message of the expected kind and version."""


T = TypeVar("T", bound="Message")
_REGISTRY: dict[str, type["Message"]] = {}


def now_ns() -> int:
    return time.time_ns()


@dataclasses.dataclass
class Message:
    """Base of all bus messages.  Subclasses add fields; ``bytes`` fields travel as blobs.

    ``RANGES``: field -> (lo, hi) for numbers (lists of numbers: each item).
    ``CAPS``: list field -> the :class:`MessageLimits` attribute that caps its length (default
    ``max_list``).
    """

    KIND: ClassVar[str] = ""
    VERSION: ClassVar[int] = 1
    RANGES: ClassVar[dict[str, tuple[float, float]]] = {}
    CAPS: ClassVar[dict[str, str]] = {}
    t_ns: int = dataclasses.field(default_factory=now_ns, kw_only=True)
    seq: int = dataclasses.field(default=0, kw_only=True)
    src: str = dataclasses.field(default="", kw_only=True)

    def body(self) -> tuple[dict[str, Any], list[bytes]]:
        body: dict[str, Any] = {}
        blobs: list[bytes] = []
        for f in dataclasses.fields(self):
            if f.name in ("t_ns", "seq", "src"):
                continue
            value = getattr(self, f.name)
            if isinstance(value, (bytes, bytearray, memoryview)):
                body[f.name] = {"$blob": len(blobs)}
                blobs.append(bytes(value))
            else:
                body[f.name] = value
        return body, blobs

    @classmethod
    def from_body(cls: type[T], body: dict[str, Any], blobs: list[bytes], **header: Any) -> T:
        names = {f.name for f in dataclasses.fields(cls)}
        kwargs = {}
        for key, value in body.items():
            if key not in names or key in ("t_ns", "seq", "src"):
                raise DecodeError(f"{cls.KIND} v{cls.VERSION}: unexpected field {str(key)[:60]!r}")
            if isinstance(value, dict) and set(value) == {"$blob"}:
                ref = value["$blob"]
                if not isinstance(ref, int) or isinstance(ref, bool) or not 0 <= ref < len(blobs):
                    raise DecodeError(f"{cls.KIND}: field {key!r} refers to a missing blob")
                value = blobs[ref]
            kwargs[key] = value
        try:
            return cls(**kwargs, **header)
        except TypeError as exc:
            raise DecodeError(f"{cls.KIND} v{cls.VERSION}: {exc}") from None

    def check_fields(self, limits: MessageLimits = DEFAULT_LIMITS) -> None:
        """Every field against its annotation, range and cap (raises DecodeError naming the field)."""
        cls = type(self)
        for name, tp in _hints(cls).items():
            check_value(getattr(self, name), tp, f"{cls.KIND}: field {name!r}", cls.RANGES.get(name), getattr(limits, cls.CAPS.get(name, "max_list")), limits)

    def validate(self, limits: MessageLimits = DEFAULT_LIMITS) -> None:
        """Subclasses check what the annotations cannot say here and raise DecodeError."""


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls) if f.name not in ("t_ns", "seq", "src")}


def check_value(value: Any, tp: Any, where: str, rng: tuple[float, float] | None, cap: int, limits: MessageLimits) -> None:
    """``value`` against the annotation ``tp`` (numbers within ``rng``, lists of at most ``cap``
    items); raises DecodeError naming ``where`` and the path inside it."""
    try:
        _checker(tp)(value, rng, cap, limits)
    except _Bad as bad:
        raise DecodeError(f"{where}{bad.path}{bad.message}") from None


class _Bad(Exception):
    """A value that fails its check; ``path`` grows as it goes up through lists and objects."""

    def __init__(self, message: str):
        self.message, self.path = message, ""


NONE = type(None)


@functools.cache
def _checker(tp: Any) -> Callable[[Any, Any, int, MessageLimits], None]:
    """The check of one annotation, built once per type (decoding runs it for every field of every message)."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if tp is Any:
        return lambda v, rng, cap, lim: None
    if origin in (typing.Union, types.UnionType):
        none_ok, inner = NONE in args, [_checker(a) for a in args if a is not NONE]

        def union(v, rng, cap, lim):
            if v is None and none_ok:
                return
            for i, chk in enumerate(inner):
                try:
                    return chk(v, rng, cap, lim)
                except _Bad:
                    if len(inner) == 1 or i == len(inner) - 1:
                        raise
        return union
    if tp is bool or tp is bytes:
        what = "true or false" if tp is bool else "a binary blob"

        def exact(v, rng, cap, lim):
            if type(v) is not tp:
                raise _Bad(f" must be {what}, got {_show(v)}")
        return exact
    if tp is int or tp is float:
        kinds, what, default = ((int,), "an integer", INT64) if tp is int else ((int, float), "a finite number", (-1e15, 1e15))

        def number(v, rng, cap, lim):
            if type(v) not in kinds:
                raise _Bad(f" must be {what}, got {_show(v)}")
            lo, hi = rng or default
            if not (lo <= v <= hi and math.isfinite(v)):
                raise _Bad(f": {_show(v)} is out of range [{lo}, {hi}]")
        return number
    if tp is str:
        def string(v, rng, cap, lim):
            if type(v) is not str:
                raise _Bad(f" must be a string, got {_show(v)}")
            if len(v) > lim.max_string:
                raise _Bad(f": string of {len(v)} characters (at most {lim.max_string})")
        return string
    if origin is list or tp is list:
        item = _checker(args[0]) if args else None

        def listing(v, rng, cap, lim):
            if type(v) is not list:
                raise _Bad(f" must be a list, got {_show(v)}")
            if len(v) > cap:
                raise _Bad(f": {len(v)} items (at most {cap})")
            if item is not None:
                for i, x in enumerate(v):
                    try:
                        item(x, rng, lim.max_list, lim)
                    except _Bad as bad:
                        bad.path = f"[{i}]{bad.path}"
                        raise
        return listing
    if origin is dict or tp is dict:
        key, val = (_checker(args[0]), _checker(args[1])) if args else (None, None)

        def mapping(v, rng, cap, lim):
            if type(v) is not dict:
                raise _Bad(f" must be an object, got {_show(v)}")
            if len(v) > cap:
                raise _Bad(f": {len(v)} keys (at most {cap})")
            if key is not None:
                for k, x in v.items():
                    try:
                        key(k, None, cap, lim)
                    except _Bad as bad:
                        bad.path = f" key{bad.path}"
                        raise
                    try:
                        val(x, rng, lim.max_list, lim)
                    except _Bad as bad:
                        bad.path = f"[{str(k)[:40]!r}]{bad.path}"
                        raise
        return mapping
    raise TypeError(f"cannot check values of type {tp}")  # a message class annotated with a type this checker does not know


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def message(cls: type[T]) -> type[T]:
    """Register a Message subclass (decorator)."""
    if not cls.KIND:
        raise TypeError(f"{cls.__name__} needs a KIND")
    if cls.KIND in _REGISTRY and _REGISTRY[cls.KIND] is not cls:
        raise TypeError(f"message kind {cls.KIND!r} registered twice")
    _REGISTRY[cls.KIND] = cls
    return cls


def encode(msg: Message) -> bytes:
    body, blobs = msg.body()
    header = {"kind": msg.KIND, "v": msg.VERSION, "t": int(msg.t_ns), "seq": int(msg.seq), "src": msg.src,
              "body": body, "blobs": [len(b) for b in blobs]}
    head = json.dumps(header, separators=(",", ":"), allow_nan=False).encode()
    return b"".join([_HEAD.pack(MAGIC, FORMAT, len(head)), head, *blobs])


# ------------------------------------------------------------------ decoding
_STRING = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"')


_NOT_BRACKETS = bytes(b for b in range(256) if b not in b"[]{}")


def json_depth(raw: bytes, limit: int | None = None) -> int:
    """Deepest nesting of objects and lists in JSON text (strings skipped), without parsing it.
    With ``limit``: a text with no more brackets than that is not measured (it cannot be deeper)."""
    if limit is not None and raw.count(b"[") + raw.count(b"{") <= limit:
        return 0
    a = np.frombuffer(_STRING.sub(b'""', raw).translate(None, _NOT_BRACKETS), np.uint8)
    if not a.size:
        return 0
    opening = (a == 91) | (a == 123)  # '[' '{'
    return int(np.cumsum(np.where(opening, 1, -1)).max())


def _constant(name: str):
    raise DecodeError(f"header holds {name}, which is not a number JSON allows")


def _float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise DecodeError(f"header holds {text[:30]}, which does not fit a 64-bit float")
    return value


def decode(payload: bytes | bytearray | memoryview, expected: type[T] | None = None,
           limits: MessageLimits | None = None) -> T | Message:
    """Decode a payload; with ``expected`` only that kind is accepted.  Raises only DecodeError."""
    try:
        return _decode(payload, expected, limits or DEFAULT_LIMITS)
    except DecodeError:
        raise
    except Exception as exc:  # anything else is a bug of a check above, never a reason to kill a subscriber
        raise DecodeError(f"undecodable message ({type(exc).__name__}: {str(exc)[:120]})") from None


def _decode(payload, expected, limits: MessageLimits):
    data = bytes(payload)
    if len(data) < _HEAD.size:
        raise DecodeError(f"payload of {len(data)} bytes is too short for a message")
    magic, fmt, hlen = _HEAD.unpack_from(data)
    if magic != MAGIC:
        raise DecodeError("not an eldercare message (bad magic)")
    if fmt != FORMAT:
        raise DecodeError(f"unsupported envelope format {fmt} (this build reads {FORMAT})")
    if hlen > min(MAX_HEADER, limits.max_header_bytes) or _HEAD.size + hlen > len(data):
        raise DecodeError(f"header length {hlen} exceeds the payload or the limit of {limits.max_header_bytes} bytes")
    raw = data[_HEAD.size:_HEAD.size + hlen]
    depth = json_depth(raw, limits.max_json_depth)
    if depth > limits.max_json_depth:
        raise DecodeError(f"header is nested {depth} deep (at most {limits.max_json_depth})")
    try:
        header = json.loads(raw, parse_constant=_constant, parse_float=_float)  # integers: range-checked per field
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DecodeError(f"header is not JSON: {exc}") from None
    if not isinstance(header, dict):
        raise DecodeError("header is not a JSON object")
    kind, version = header.get("kind"), header.get("v")
    cls = _REGISTRY.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise DecodeError(f"unknown message kind {_show(kind)}")
    if expected is not None and cls is not expected:
        raise DecodeError(f"expected a {expected.KIND!r} message, got {kind!r}")
    if version != cls.VERSION:
        raise DecodeError(f"{kind!r} schema version {_show(version)} is not supported (this build reads v{cls.VERSION})")
    sizes = header.get("blobs", [])
    if not isinstance(sizes, list) or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in sizes):
        raise DecodeError(f"{kind}: bad blob table")
    if len(sizes) > limits.max_blobs:
        raise DecodeError(f"{kind}: {len(sizes)} blobs (at most {limits.max_blobs})")
    pos = _HEAD.size + hlen
    if pos + sum(sizes) != len(data):
        raise DecodeError(f"{kind}: blob sizes {sum(sizes)} do not match the {len(data) - pos} bytes that follow the header")
    blobs = []
    for s in sizes:
        blobs.append(data[pos:pos + s])
        pos += s
    t, seq, src, body = header.get("t"), header.get("seq"), header.get("src", ""), header.get("body", {})
    if not isinstance(t, int) or not isinstance(seq, int) or not isinstance(src, str) or not isinstance(body, dict) \
            or isinstance(t, bool) or isinstance(seq, bool):
        raise DecodeError(f"{kind}: header needs integer t and seq, string src and an object body")
    if not EPOCH_NS[0] <= t <= EPOCH_NS[1] or not INT64[0] <= seq <= INT64[1] or len(src) > limits.max_string:
        raise DecodeError(f"{kind}: header t {t} or seq {seq} out of range, or src too long")
    msg = cls.from_body(body, blobs, t_ns=t, seq=seq, src=src)
    msg.check_fields(limits)
    try:
        msg.validate(limits)
    except DecodeError:
        raise
    except (TypeError, ValueError, KeyError, IndexError, AttributeError) as exc:
        raise DecodeError(f"{kind}: invalid content: {exc}") from None
    return msg


@message
@dataclasses.dataclass
class ServiceStatus(Message):
    """Periodic status of one service instance (``eldercare/<site>/status/<service>/<instance>``)."""

    KIND: ClassVar[str] = "status"
    service: str = ""
    instance: str = ""
    ready: bool = False
    reasons: list[str] = dataclasses.field(default_factory=list)
    details: dict[str, Any] = dataclasses.field(default_factory=dict)

    def validate(self, limits: MessageLimits = DEFAULT_LIMITS) -> None:
        """The annotations say it all (strings, a boolean, a list of strings, an object)."""
