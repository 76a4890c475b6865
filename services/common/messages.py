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
"""
from __future__ import annotations

import dataclasses
import json
import struct
import time
from typing import Any, ClassVar, TypeVar

MAGIC = b"ECM"
FORMAT = 1
_HEAD = struct.Struct(">3sBI")
MAX_HEADER = 1 << 20


class DecodeError(ValueError):
    """A payload is not a valid message of the expected kind and version."""


T = TypeVar("T", bound="Message")
_REGISTRY: dict[str, type["Message"]] = {}


def now_ns() -> int:
    return time.time_ns()


@dataclasses.dataclass
class Message:
    """Base of all bus messages.  Subclasses add fields; ``bytes`` fields travel as blobs."""

    KIND: ClassVar[str] = ""
    VERSION: ClassVar[int] = 1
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
            if key not in names:
                raise DecodeError(f"{cls.KIND} v{cls.VERSION}: unexpected field {key!r}")
            if isinstance(value, dict) and set(value) == {"$blob"}:
                try:
                    value = blobs[int(value["$blob"])]
                except (IndexError, ValueError, TypeError):
                    raise DecodeError(f"{cls.KIND}: field {key!r} refers to a missing blob") from None
            kwargs[key] = value
        try:
            return cls(**kwargs, **header)
        except TypeError as exc:
            raise DecodeError(f"{cls.KIND} v{cls.VERSION}: {exc}") from None

    def validate(self) -> None:
        """Subclasses check field types and ranges here and raise DecodeError."""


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


def decode(payload: bytes | bytearray | memoryview, expected: type[T] | None = None) -> T | Message:
    """Decode a payload; with ``expected`` only that kind is accepted."""
    data = bytes(payload)
    if len(data) < _HEAD.size:
        raise DecodeError(f"payload of {len(data)} bytes is too short for a message")
    magic, fmt, hlen = _HEAD.unpack_from(data)
    if magic != MAGIC:
        raise DecodeError("not an eldercare message (bad magic)")
    if fmt != FORMAT:
        raise DecodeError(f"unsupported envelope format {fmt} (this build reads {FORMAT})")
    if hlen > MAX_HEADER or _HEAD.size + hlen > len(data):
        raise DecodeError(f"header length {hlen} exceeds the payload")
    try:
        header = json.loads(data[_HEAD.size:_HEAD.size + hlen])
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DecodeError(f"header is not JSON: {exc}") from None
    if not isinstance(header, dict):
        raise DecodeError("header is not a JSON object")
    kind, version = header.get("kind"), header.get("v")
    cls = _REGISTRY.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise DecodeError(f"unknown message kind {kind!r}")
    if expected is not None and cls is not expected:
        raise DecodeError(f"expected a {expected.KIND!r} message, got {kind!r}")
    if version != cls.VERSION:
        raise DecodeError(f"{kind!r} schema version {version!r} is not supported (this build reads v{cls.VERSION})")
    sizes = header.get("blobs", [])
    if not isinstance(sizes, list) or not all(isinstance(s, int) and s >= 0 for s in sizes):
        raise DecodeError(f"{kind}: bad blob table")
    pos = _HEAD.size + hlen
    if pos + sum(sizes) != len(data):
        raise DecodeError(f"{kind}: blob sizes {sum(sizes)} do not match the {len(data) - pos} bytes that follow the header")
    blobs = []
    for s in sizes:
        blobs.append(data[pos:pos + s])
        pos += s
    t, seq, src, body = header.get("t"), header.get("seq"), header.get("src", ""), header.get("body", {})
    if not isinstance(t, int) or not isinstance(seq, int) or not isinstance(src, str) or not isinstance(body, dict):
        raise DecodeError(f"{kind}: header needs integer t and seq, string src and an object body")
    msg = cls.from_body(body, blobs, t_ns=t, seq=seq, src=src)
    try:
        msg.validate()
    except DecodeError:
        raise
    except (TypeError, ValueError, KeyError) as exc:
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

    def validate(self) -> None:
        if not isinstance(self.service, str) or not isinstance(self.instance, str) or not isinstance(self.ready, bool):
            raise DecodeError("status: service and instance must be strings and ready a boolean")
        if not isinstance(self.reasons, list) or not isinstance(self.details, dict):
            raise DecodeError("status: reasons must be a list and details an object")
