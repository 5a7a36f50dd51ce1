"""Fuzz: the host's record parser (usloc_desktop.board.stream.StreamParser) on streams of the
board's own records (usloc.records.Encoder) mixed with any noise, split anywhere, torn and
bit-flipped: never an exception, never a record that was not written, every intact record
recovered, the same records however the bytes arrive, linear time. Profiles: tests/fuzzing.py."""
import time

from hypothesis import given, strategies as st

from fuzzing import fuzz
from usloc import dsp, records, solve
from usloc_desktop.board import stream

ENC = records.Encoder(7)
TOKENS = [s.encode() for s in dsp.REASONS[1:]] + [b"no_frame"]
mm = st.floats(-2e9, 2e9, allow_nan=False)


@st.composite
def fix_record(draw):
    n = draw(st.integers(0, records.MAX_BEACONS))
    ids = [draw(st.integers(1, 254)) for _ in range(n)]
    values = [draw(st.floats(0, 1e7)) for _ in range(n)]
    reasons = [draw(st.sampled_from([None, None] + TOKENS)) for _ in range(n)]
    k = ENC.fix_sentence(draw(st.integers(0, 2 ** 30)), draw(st.integers(0, 65535)),
                         draw(st.booleans()), draw(st.sampled_from(solve.REASONS)).encode(),
                         draw(st.booleans()), draw(mm), draw(mm), draw(mm),
                         draw(st.floats(0, 1e6)), n, ids, values, reasons)
    return bytes(ENC.text_view(k))


@st.composite
def notice_record(draw):
    k = ENC.notice(draw(st.integers(0, 2 ** 30)), draw(st.sampled_from([b"INFO", b"WARN",
                                                                          b"ERROR"])),
                   draw(st.text(max_size=600)))
    return bytes(ENC.text_view(k))


@st.composite
def mm_record(draw):
    t = draw(st.integers(0, 2 ** 32 - 1))
    if draw(st.booleans()):
        k = ENC.mm_position(t, draw(st.booleans()), draw(mm), draw(mm), draw(mm))
    else:
        n = draw(st.integers(0, 6))
        k = ENC.mm_distances(t, n, [draw(st.integers(1, 254)) for _ in range(n)],
                             [draw(st.floats(0, 1e6)) for _ in range(n)],
                             [draw(st.sampled_from([None, b"low_snr"])) for _ in range(n)])
    return bytes(ENC.binary_view(k))


record = st.one_of(fix_record(), notice_record(), mm_record())
# noise with the framing bytes well represented: '$', 0xFF 0x47, line ends, '*'
noise = st.lists(st.one_of(st.binary(max_size=40), st.sampled_from(
    [b"$", b"\xff", b"\xff\x47", b"\n", b"\r\n", b"*", b"$USLOC,", b"$USTXT,", b"*00\r\n"])),
    max_size=6).map(b"".join)


def _decode(r):
    return stream.decode_sentence(r) if r[:1] == b"$" else stream.decode_packet(r)


def _parse(data, cuts):
    """Feed data in pieces cut at the given offsets, then flush: (records, parser)."""
    p = stream.StreamParser()
    got = []
    last = 0
    for c in sorted(set(cuts)) + [len(data)]:
        got += p.feed(data[last:c])
        last = c
    got += p.flush()
    return got, p


@fuzz(150)
@given(data=st.binary(max_size=3000), cuts=st.lists(st.integers(0, 3000), max_size=30))
def test_any_bytes_split_anywhere_never_raise_and_read_alike(data, cuts):
    cuts = [c for c in cuts if c <= len(data)]
    whole, p = _parse(data, [])
    split, q = _parse(data, cuts)
    assert split == whole
    assert (q.bad_checksum, q.bad_format, q.torn, q.garbage_bytes) == \
        (p.bad_checksum, p.bad_format, p.torn, p.garbage_bytes)
    assert p.garbage_bytes + sum(1 for _ in whole) <= len(data) + 1


@fuzz(150)
@given(recs=st.lists(record, min_size=1, max_size=12),
       gaps=st.lists(noise, min_size=13, max_size=13),
       cuts=st.lists(st.integers(0, 20000), max_size=20))
def test_every_record_among_any_noise_comes_out_exactly_once(recs, gaps, cuts):
    gaps = gaps[:len(recs) + 1]
    data = gaps[0] + b"".join(r + g for r, g in zip(recs, gaps[1:]))
    got, p = _parse(data, [c for c in cuts if c <= len(data)])
    assert got == [_decode(r) for r in recs]
    assert p.garbage_bytes == sum(len(g) for g in gaps)


@fuzz(150)
@given(recs=st.lists(record, min_size=2, max_size=12), data=st.data())
def test_a_torn_record_costs_only_itself(recs, data):
    torn = data.draw(st.sets(st.integers(0, len(recs) - 1), min_size=1))
    out = b""
    want = []
    for k, r in enumerate(recs):
        if k in torn:
            out += r[:data.draw(st.integers(1, len(r) - 1))]
        else:
            out += r
            want.append(_decode(r))
    cuts = data.draw(st.lists(st.integers(0, len(out)), max_size=10))
    got, p = _parse(out, cuts)
    assert got == want
    assert p.garbage_bytes == len(out) - sum(len(r) for k, r in enumerate(recs) if k not in torn)


@fuzz(150)
@given(recs=st.lists(record, min_size=1, max_size=10), data=st.data())
def test_a_flipped_bit_costs_only_its_record(recs, data):
    k = data.draw(st.integers(0, len(recs) - 1))
    bad = bytearray(recs[k])
    i = data.draw(st.integers(0, len(bad) - 1))
    bad[i] ^= 1 << data.draw(st.integers(0, 7))
    out = b"".join(bytes(bad) if j == k else r for j, r in enumerate(recs))
    got, p = _parse(out, data.draw(st.lists(st.integers(0, len(out)), max_size=10)))
    assert got == [_decode(r) for j, r in enumerate(recs) if j != k]
    assert p.garbage_bytes == len(bad)  # the bad record's bytes, each counted once


@fuzz(10)
@given(unit=st.lists(st.sampled_from([b"$", b"$USLOC,1", b"\xff\x47", b"\xff", b"x", b"*",
                                      b"\r"]), min_size=1, max_size=8).map(b"".join),
       chunk=st.sampled_from([1, 7, 4096, 1 << 20]))
def test_adversarial_streams_take_linear_time(unit, chunk):
    # 60 KB of a repeated false start, fed in pieces: a quadratic scan takes seconds on the
    # '$' run alone (8.8 s for 100 KB before the fix); linear is some tens of ms
    data = unit * (60000 // len(unit)) + b"\n" + bytes(ENC.text_view(ENC.notice(1, b"INFO",
                                                                               "end")))
    t = time.perf_counter()
    got, p = _parse(data, range(chunk, len(data), chunk))
    assert time.perf_counter() - t < 4.0
    assert got[-1] == {"type": "notice", "t_ms": 1, "level": "INFO", "message": "end"}
