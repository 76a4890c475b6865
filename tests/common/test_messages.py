import dataclasses
import json
import struct
from typing import ClassVar

import pytest

from services.common.messages import DecodeError, Message, ServiceStatus, decode, encode, message


@message
@dataclasses.dataclass
class Sample(Message):
    KIND: ClassVar[str] = "test-sample"
    name: str = ""
    mask: bytes = b""


def test_round_trip_keeps_header_fields_and_blobs():
    msg = Sample(name="cam1", mask=bytes(range(256)) * 3, t_ns=123, seq=7, src="capture/cam1")
    back = decode(encode(msg))
    assert back == msg
    assert isinstance(back, Sample)


def test_blobs_travel_raw_not_as_text():
    blob = b"\x00\xff" * 1000
    payload = encode(Sample(mask=blob))
    assert blob in payload
    assert len(payload) < len(blob) + 300


def test_expected_kind_is_enforced():
    payload = encode(ServiceStatus(service="alarm", instance="main"))
    with pytest.raises(DecodeError, match="expected a 'test-sample' message"):
        decode(payload, Sample)


def _tamper(payload: bytes, **changes) -> bytes:
    hlen = struct.unpack_from(">I", payload, 4)[0]
    header = json.loads(payload[8:8 + hlen])
    header.update(changes)
    head = json.dumps(header).encode()
    return payload[:4] + struct.pack(">I", len(head)) + head + payload[8 + hlen:]


@pytest.mark.parametrize(
    "payload, reason",
    [
        (b"", "too short"),
        (b"hello world, not a message", "bad magic"),
        (b"ECM\x02\x00\x00\x00\x00", "unsupported envelope format"),
        (b"ECM\x01\x00\x00\x00\x05{nope", "not JSON"),
        (b"ECM\x01\x00\x00\xff\xff{}", "exceeds the payload"),
        (_tamper(encode(Sample()), v=99), "schema version 99 is not supported"),
        (_tamper(encode(Sample()), kind="nope"), "unknown message kind"),
        (_tamper(encode(Sample()), seq="x"), "integer t and seq"),
        (_tamper(encode(Sample(mask=b"abc")), blobs=[5]), "do not match"),
        (_tamper(encode(Sample()), body={"colour": 1}), "unexpected field 'colour'"),
        (_tamper(encode(ServiceStatus()), body={"ready": "yes"}), "field 'ready' must be true or false"),
    ],
)
def test_bad_payloads_are_rejected_with_a_reason(payload, reason):
    with pytest.raises(DecodeError, match=reason):
        decode(payload)
