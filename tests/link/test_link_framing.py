"""Framing: chunking, noise, bit flips, dropped bytes, bad length bytes, unknown IDs, loss."""

from __future__ import annotations

import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from linkkit import decode_all, encoder, mod, payload_key, sample_frames

from groundstation.link.framing import FrameParser, frame_msgid
from groundstation.link.stats import LinkStats

FRAMES = sample_frames(60, seed=3)
EXPECTED = decode_all(FRAMES)
STREAM = b"".join(FRAMES)


def new_parser() -> FrameParser:
    stats = LinkStats({k: c.msgname for k, c in mod.mavlink_map.items()})
    return FrameParser(mod.MAVLink(None), mod.mavlink_map, stats)


def feed_chunks(parser: FrameParser, data: bytes, cuts: list[int]) -> list[tuple]:
    out, prev = [], 0
    for c in sorted(set(cuts)) + [len(data)]:
        out += [payload_key(m) for m in parser.feed(data[prev:c])]
        prev = c
    return out


def is_subsequence(sub: list, full: list) -> bool:
    it = iter(full)
    return all(any(x == y for y in it) for x in sub)


def test_clean_stream_decodes_every_frame_with_counts():
    p = new_parser()
    got = [payload_key(m) for m in p.feed(STREAM)]
    assert got == EXPECTED
    s = p.stats
    assert sum(s.rx_counts.values()) == len(FRAMES)
    assert s.bad_crc == s.bad_data == s.noise_bytes == s.unknown_id == 0
    assert s.comp_received[(1, 1)] == len(FRAMES) and s.comp_lost.get((1, 1), 0) == 0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(0, len(STREAM)), max_size=40))
def test_any_chunking_gives_the_same_messages(cuts):
    assert feed_chunks(new_parser(), STREAM, cuts) == EXPECTED


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.tuples(st.integers(0, len(FRAMES)), st.binary(min_size=1, max_size=300)),
        min_size=1,
        max_size=6,
    ),
    st.lists(st.integers(0, 4000), max_size=10),
)
def test_noise_between_frames_is_counted_and_every_frame_recovered(noises, cuts):
    where = dict(noises)
    data = b"".join(where.get(k, b"") + fr for k, fr in enumerate(FRAMES)) + where.get(
        len(FRAMES), b""
    )
    p = new_parser()
    got = feed_chunks(p, data, cuts)
    assert got == EXPECTED
    s = p.stats
    if len(FRAMES) not in where:  # trailing noise may still be held back as a partial frame
        assert s.bad_data + s.bad_crc + s.unknown_id >= 1


@settings(max_examples=80, deadline=None)
@given(st.lists(st.integers(0, len(STREAM) * 8 - 1), min_size=1, max_size=8, unique=True))
def test_bit_flips_lose_only_the_damaged_frames(bits):
    data = bytearray(STREAM)
    for b in bits:
        data[b // 8] ^= 1 << (b % 8)
    bounds, pos = [], 0
    for fr in FRAMES:
        bounds.append((pos, pos + len(fr)))
        pos += len(fr)
    damaged = {k for k, (a, z) in enumerate(bounds) for b in bits if a <= b // 8 < z}
    p = new_parser()
    got = [payload_key(m) for m in p.feed(bytes(data))]
    untouched = [EXPECTED[k] for k in range(len(FRAMES)) if k not in damaged]
    assert is_subsequence(untouched, got)  # every undamaged frame is recovered
    assert is_subsequence(got, EXPECTED)  # nothing fabricated
    assert len(got) == len(untouched)  # damaged frames are not delivered
    s = p.stats
    assert s.bad_crc + s.bad_data + s.unknown_id >= 1


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.integers(0, len(STREAM) - 1), st.integers(1, 30)), min_size=1, max_size=5)
)
def test_dropped_bytes_lose_only_the_cut_frames(drops):
    keep = bytearray()
    dropped = set()
    for a, ln in drops:
        dropped.update(range(a, min(a + ln, len(STREAM))))
    keep = bytes(b for i, b in enumerate(STREAM) if i not in dropped)
    bounds, pos = [], 0
    for fr in FRAMES:
        bounds.append((pos, pos + len(fr)))
        pos += len(fr)
    cut = {k for k, (a, z) in enumerate(bounds) if any(a <= i < z for i in dropped)}
    # a drop that starts just after one frame's start byte and ends just after the next
    # one's leaves that next frame intact (the first start byte stands in for its own)
    cut = {k for k in cut if FRAMES[k] not in keep}
    p = new_parser()
    got = [payload_key(m) for m in p.feed(keep)]
    assert got == [EXPECTED[k] for k in range(len(FRAMES)) if k not in cut]
    kept = [k for k in range(len(FRAMES)) if k not in cut]
    if kept:  # sequence gaps show exactly the frames lost between the first and last seen
        inside = [k for k in cut if kept[0] < k < kept[-1]]
        assert p.stats.comp_lost.get((1, 1), 0) == len(inside)


@pytest.mark.parametrize("bad_len", [0, 3, 200, 255])
def test_bad_length_byte_recovers_frames_pymavlink_swallows(bad_len):
    frames = sample_frames(40, seed=9)
    k = 5
    damaged = bytearray(frames[k])
    if damaged[1] == bad_len:
        bad_len ^= 1
    damaged[1] = bad_len
    data = b"".join(frames[:k]) + bytes(damaged) + b"".join(frames[k + 1 :])
    expected = decode_all(frames[:k] + frames[k + 1 :])

    p = new_parser()
    got = [payload_key(m) for m in p.feed(data)]
    assert got == expected
    assert p.stats.bad_crc + p.stats.bad_data >= 1

    bare = mod.MAVLink(None)
    bare.robust_parsing = True
    bare_got = [
        payload_key(m) for m in (bare.parse_buffer(data) or []) if m.get_type() != "BAD_DATA"
    ]
    if bad_len > len(frames[k]):  # pymavlink trusts the length and swallows the next frames
        assert len(bare_got) < len(expected)


def _unknown_frame(msg_id: int, payload: bytes, seq: int = 0) -> bytes:
    """A well-formed MAVLink 2 frame of an ID the dialect lacks (CRC with extra 0)."""
    hdr = bytes(
        [0xFD, len(payload), 0, 0, seq, 1, 1, msg_id & 0xFF, (msg_id >> 8) & 0xFF, msg_id >> 16]
    )
    crc = mod.x25crc(hdr[1:] + payload)
    crc.accumulate(bytes([0]))
    return hdr + payload + crc.crc.to_bytes(2, "little")


def test_unknown_ids_are_dropped_and_counted():
    assert 60000 not in mod.mavlink_map
    unknown = _unknown_frame(60000, bytes(range(40)))
    data = FRAMES[0] + unknown + FRAMES[1] + unknown + unknown + FRAMES[2] + unknown
    p = new_parser()
    got = [payload_key(m) for m in p.feed(data)]
    assert got == EXPECTED[:3]
    assert p.stats.unknown_id == 4
    assert all(m.get_type() != "UNKNOWN_60000" for m in new_parser().feed(data))


def test_noise_header_with_unknown_id_does_not_hide_following_frames():
    # 0xFD, length 200, an unknown ID: pymavlink would skip 212 bytes of good frames.
    fake = bytes([0xFD, 200, 0, 0, 0, 9, 9, 0x33, 0x33, 0x33])
    data = FRAMES[0] + fake + b"".join(FRAMES[1:20])
    p = new_parser()
    assert [payload_key(m) for m in p.feed(data)] == EXPECTED[:20]
    assert p.stats.unknown_id == 0 and p.stats.bad_data >= 1


def test_sequence_gaps_count_loss_per_component():
    a = sample_frames(30, seed=1, system_id=1, component_id=1)
    b = sample_frames(30, seed=2, system_id=1, component_id=2)
    kept_a = [fr for i, fr in enumerate(a) if i not in (4, 5, 6, 20)]
    data = b"".join(x for pair in zip(kept_a, b, strict=False) for x in pair)
    p = new_parser()
    p.feed(data)
    assert p.stats.comp_lost[(1, 1)] == 4
    assert p.stats.comp_lost.get((1, 2), 0) == 0
    assert p.stats.loss_fraction(1, 1) == pytest.approx(4 / 30)


def test_random_garbage_never_crashes():
    rng = random.Random(5)
    p = new_parser()
    for _ in range(200):
        chunk = bytes(rng.getrandbits(8) for _ in range(rng.randrange(1, 600)))
        if rng.random() < 0.3:
            chunk = chunk.replace(b"\x00", b"\xfd")
        p.feed(chunk)
    got = [payload_key(m) for m in p.feed(STREAM)]
    # after the garbage the clean stream comes through (the first frame may merge with a tail)
    assert is_subsequence(EXPECTED[2:], got)


def test_frame_msgid():
    mav = encoder()
    mav.send(mav.vtvl_tof_encode(1, 2.0, 1))
    assert frame_msgid(mav.file.frames[0]) == mod.MAVLINK_MSG_ID_VTVL_TOF
    assert frame_msgid(b"\x00\x01") == -1
