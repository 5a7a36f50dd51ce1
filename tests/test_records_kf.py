"""$USKF, the tag's range filter record: the documented text, read back by the host parser,
the covariance's sigmas and x-y correlation, and the same bytes from the MicroPython encoder."""
import functools
import math

from conftest import run_micropython
from usloc import records
from usloc_desktop.board import stream

X = [900.25, -1.5, 2720.0, 512.25, -3.0, 0.0]
P = [0.0] * 36
for i, v in enumerate((4.0, 9.0, 0.25, 100.0, 100.0, 1.0)):
    P[i * 7] = v
P[1] = P[6] = -1.5  # x-y covariance: correlation -1.5 / (2 x 3) = -0.25


def sentence(state=1, enc=None):
    enc = enc or records.Encoder()
    n = enc.kf_sentence(123456, 7, state, 123450123, X, P, 6, 3, 1)
    return bytes(enc.text_view(n))


def test_kf_sentence_is_the_documented_text():
    body = (b"USKF,123456,7,1,123450123,900.250,-1.500,2720.000,512.250,-3.000,0.000,2.000,"
            b"3.000,0.500,-0.2500,3,1")
    xor = functools.reduce(lambda a, b: a ^ b, body)
    assert sentence() == b"$" + body + b"*%02X\r\n" % xor


def test_kf_sentence_round_trips_and_a_stopped_filter_reads_zeros():
    r = stream.decode_sentence(sentence())
    assert r == {"type": "filtered", "t_ms": 123456, "seq": 7, "state": 1, "running": True,
                 "epoch_us": 123450123, "x_mm": 900.25, "y_mm": -1.5, "z_mm": 2720.0,
                 "vx_mm_s": 512.25, "vy_mm_s": -3.0, "vz_mm_s": 0.0, "sx_mm": 2.0, "sy_mm": 3.0,
                 "sz_mm": 0.5, "rxy": -0.25, "used": 3, "gated": 1}
    r = stream.decode_sentence(sentence(state=0))
    assert not r["running"] and r["x_mm"] == r["sx_mm"] == r["rxy"] == 0.0
    # torn or unknown content: a format error, as for $USLOC
    bad = sentence().replace(b",3,1*", b",3*")
    body = bad[1:bad.index(b"*")]
    bad = b"$" + body + b"*%02X\r\n" % functools.reduce(lambda a, b: a ^ b, body)
    try:
        stream.decode_sentence(bad)
        raise AssertionError("accepted")
    except ValueError as e:
        assert e.args == ("format",)


def test_the_longest_kf_sentence_fits():
    enc = records.Encoder()
    big = [-1.0e9] * 6
    n = enc.kf_sentence(2 ** 30 - 1, 65535, 2, 2 ** 30 - 1, big, [1.0e18] * 36, 6, 16, 16)
    assert n <= records.TEXT_MAX
    r = stream.decode_sentence(bytes(enc.text_view(n)))
    assert r["x_mm"] == -1.0e9 and r["sx_mm"] == 1.0e9 and math.isclose(r["rxy"], 1.0)


def test_a_nine_state_filter_reads_its_own_diagonal():
    # order 3 (x, v, a per axis): P is 9 x 9, the sigmas and rxy from its own places
    P9 = [0.0] * 81
    for i, v in enumerate((4.0, 9.0, 0.25)):
        P9[i * 10] = v
    P9[1] = P9[9] = 3.0
    enc = records.Encoder()
    n = enc.kf_sentence(1, 2, 1, 3, X + [0.0] * 3, P9, 9, 3, 0)
    r = stream.decode_sentence(bytes(enc.text_view(n)))
    assert (r["sx_mm"], r["sy_mm"], r["sz_mm"], r["rxy"]) == (2.0, 3.0, 0.5, 0.5)


def test_board_encoder_writes_the_same_bytes():
    out = run_micropython("""
from usloc import records
from array import array
enc = records.Encoder()
X = array("d", %r)
P = array("d", %r)
for state in (0, 1, 2):
    n = enc.kf_sentence(123456, 7, state, 123450123, X, P, 6, 3, 1)
    print(bytes(enc.text_view(n)).hex())
""" % (X, P))
    assert out.split() == [sentence(s).hex() for s in (0, 1, 2)]
