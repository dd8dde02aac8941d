"""The lean framing (link/fast_codec.py) is byte- and field-identical to pymavlink's, for
every message of the dialect, and leaves every refusal to pymavlink."""

from __future__ import annotations

import random
import struct
import types

import pytest

from groundstation import dialect
from groundstation.link.fast_codec import FastDecoder, FrameWriter

MOD = dialect.load()
INT_RANGES = {
    "uint8_t": (0, 0xFF), "int8_t": (-0x80, 0x7F), "uint16_t": (0, 0xFFFF),
    "int16_t": (-0x8000, 0x7FFF), "uint32_t": (0, 0xFFFFFFFF),
    "int32_t": (-0x80000000, 0x7FFFFFFF), "uint64_t": (0, 2**64 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
}


def _value(rng: random.Random, ftype: str, zero: bool):
    if ftype == "char":
        return b"" if zero else bytes(rng.randrange(32, 127) for _ in range(rng.randrange(1, 6)))
    if ftype in ("float", "double"):
        return 0.0 if zero else struct.unpack("<f", struct.pack("<f", rng.uniform(-1e4, 1e4)))[0]
    lo, hi = INT_RANGES[ftype.replace("_mavlink_version", "")]
    return 0 if zero else rng.randint(lo, hi)


def random_message(cls: type, rng: random.Random, zero_tail: bool = False):
    """An instance with random field values; ``zero_tail`` zeroes the last half of the
    fields (MAVLink 2 trims trailing zero bytes off the payload)."""
    return cls(*random_args(cls, rng, zero_tail))


def random_args(cls: type, rng: random.Random, zero_tail: bool = False) -> list:
    """Random constructor arguments for ``cls``, in declaration order."""
    args = []
    n = len(cls.fieldnames)
    # array_lengths follows the wire order (ordered_fieldnames), fieldtypes the declared
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    for i, (name, ftype) in enumerate(zip(cls.fieldnames, cls.fieldtypes, strict=True)):
        length = lengths[name]
        zero = zero_tail and i >= n // 2
        if length and ftype != "char":
            args.append([_value(rng, ftype, zero) for _ in range(length)])
        else:
            args.append(_value(rng, ftype, zero))
    return args


def _mav(**kw):
    return MOD.MAVLink(None, srcSystem=kw.get("sysid", 7), srcComponent=kw.get("compid", 9))


ALL = sorted(MOD.mavlink_map.items())


@pytest.mark.parametrize("zero_tail", [False, True])
def test_pack_is_byte_identical_for_every_message(zero_tail: bool) -> None:
    rng = random.Random(1)
    mav = _mav()
    slow = MOD.MAVLink_message._pack_pymavlink
    assert MOD.MAVLink_message._pack is not slow
    for seq, (_, cls) in enumerate(ALL * 3):
        msg = random_message(cls, rng, zero_tail)
        mav.seq = seq % 256
        fast = msg.pack(mav)
        fast_state = (bytes(msg._msgbuf), msg._payload, msg._crc, vars(msg._header))
        msg._pack = types.MethodType(slow, msg)   # this instance only: pymavlink's own
        ref = msg.pack(mav)
        assert fast == ref, cls.msgname
        assert fast_state == (bytes(msg._msgbuf), msg._payload, msg._crc, vars(msg._header))


def _same(a, b) -> None:
    assert type(a) is type(b)
    assert a.to_dict() == b.to_dict()
    assert vars(a._header) == vars(b._header)
    assert (bytes(a._msgbuf), bytes(a._payload), a._crc, a._signed) == (
        bytes(b._msgbuf), bytes(b._payload), b._crc, b._signed)


@pytest.mark.parametrize("zero_tail", [False, True])
def test_decode_is_field_identical_for_every_message(zero_tail: bool) -> None:
    rng = random.Random(2)
    tx, rx = _mav(), _mav()
    fast = FastDecoder(rx, MOD)
    assert fast.enabled
    for _, cls in ALL * 3:
        frame = random_message(cls, rng, zero_tail).pack(tx)
        tx.seq = (tx.seq + 1) % 256
        _same(fast.decode(bytearray(frame)), rx.decode(bytearray(frame)))


def test_damage_and_signing_get_pymavlink_answers() -> None:
    rng = random.Random(3)
    tx, rx = _mav(), _mav()
    fast = FastDecoder(rx, MOD)
    frame = bytearray(random_message(MOD.MAVLink_vtvl_state_message, rng).pack(tx))
    bad_crc = bytearray(frame)
    bad_crc[-1] ^= 0x55
    with pytest.raises(MOD.MAVError, match="CRC"):
        fast.decode(bad_crc)
    with pytest.raises(MOD.MAVError, match="length"):
        fast.decode(frame[:-1])
    unknown = bytearray(frame)
    unknown[7:10] = b"\x01\x02\x03"
    assert isinstance(fast.decode(unknown), MOD.MAVLink_unknown)
    # with a key, a signed frame's signature is checked and an unsigned one refused
    key = bytes(range(32))
    signer = _mav()
    signer.signing.secret_key = key
    signer.signing.sign_outgoing = True
    signer.signing.timestamp = 1
    signed = bytearray(random_message(MOD.MAVLink_heartbeat_message, rng).pack(signer))
    rx.signing.secret_key = key
    got = fast.decode(bytearray(signed))
    assert got._signed and got.get_msgId() == 0
    with pytest.raises(MOD.MAVError, match="signature"):
        fast.decode(frame)


@pytest.mark.parametrize("zero_tail", [False, True])
def test_frame_writer_is_byte_identical_for_every_message(zero_tail: bool) -> None:
    """Straight from constructor arguments, the frame pymavlink's message + pack writes;
    arguments left off take the constructor's defaults (the extension fields)."""
    rng = random.Random(4)
    mav = _mav()
    writer = FrameWriter(MOD)
    assert writer.enabled
    n_short = 0
    for seq, (_, cls) in enumerate(ALL * 3):
        args = random_args(cls, rng, zero_tail)
        mav.seq = seq % 256
        ref = cls(*args).pack(mav)
        assert writer.frame(cls.msgname, tuple(args), mav.seq, 7, 9) == ref, cls.msgname
        required = cls.__init__.__code__.co_argcount - 1 - len(cls.__init__.__defaults__ or ())
        if required < len(args):
            n_short += 1
            short = tuple(args[:required])
            assert writer.frame(cls.msgname, short, mav.seq, 7, 9) == cls(*short).pack(mav)
    assert n_short > 10   # the dialect has many messages with extension fields


def test_frame_writer_refuses_what_pymavlink_refuses() -> None:
    writer = FrameWriter(MOD)
    with pytest.raises(KeyError):
        writer.frame("NO_SUCH_MESSAGE", (), 0, 1, 1)
    with pytest.raises(struct.error):   # 300 does not fit HEARTBEAT's uint8 type
        writer.frame("HEARTBEAT", (300, 0, 0, 0, 0, 3), 0, 1, 1)
    with pytest.raises(IndexError):     # a 4-element quaternion given 3
        writer.frame("ATTITUDE_QUATERNION", (0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, [0, 0, 0]),
                     0, 1, 1)
