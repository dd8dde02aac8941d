"""Long STATUSTEXT chunking and reassembly (MAVLink 2 id/chunk_seq)."""

from hypothesis import given
from hypothesis import strategies as st

from groundstation.link.statustext import CHUNK_CHARS, StatusTextAssembler, chunks


@given(st.text(alphabet=st.characters(min_codepoint=32, max_codepoint=126), max_size=300))
def test_chunks_reassemble_to_the_text(text):
    asm = StatusTextAssembler()
    out = []
    parts = chunks(text, 7)
    assert all(len(p.encode()) <= CHUNK_CHARS for p, _, _ in parts)
    for part, text_id, seq in parts:
        out += asm.feed(1, 4, part, text_id, seq, 0.0)
    assert out == [(4, text)]


def test_lost_chunk_is_marked_and_stale_partial_delivered():
    text = "arming refused: " + "x" * 120
    parts = chunks(text, 3)
    asm = StatusTextAssembler()
    got = []
    for part, text_id, seq in (parts[0], parts[2]):
        got += asm.feed(1, 4, part, text_id, seq, 0.0)
    assert got and "[...]" in got[0][1] and got[0][1].startswith("arming refused")
    asm.feed(1, 4, parts[0][0], 9, 0, 0.0)
    assert asm.feed(1, 6, "short", 0, 0, 5.0)[0][1].startswith("arming refused")
