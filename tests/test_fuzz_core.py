"""Fuzz: the board's algorithms (usloc.dsp, usloc.solve, usloc.radio) on any input, on CPython
and on MicroPython: never an exception but the documented ValueError, never a NaN or an
infinity out, and the same results on both runtimes. Profiles: tests/fuzzing.py."""
import json
import math
import random

from hypothesis import given, strategies as st

from conftest import run_micropython
from fuzzing import fuzz, scaled
from usloc import dsp, radio, solve

N = 400  # frame length for the fuzz: every code path of the detector, a fraction of the time
WINDOW = 125


@st.composite
def frames(draw):
    kind = draw(st.sampled_from(["bytes", "burst", "flat", "clipped"]))
    n = draw(st.sampled_from([N, N, N, N - 1, 0, N + 7]))
    if kind == "bytes":
        return draw(st.binary(min_size=n, max_size=n))
    if kind == "flat":
        return bytes([draw(st.integers(0, 255))]) * n
    start = draw(st.floats(-200, N + 50))
    amp = draw(st.floats(0, 300))
    noise = draw(st.integers(0, 40))
    rng = random.Random(draw(st.integers(0, 1 << 30)))
    out = bytearray(n)
    for k in range(n):
        s = amp * math.sin(2 * math.pi * (k - start) / 6.25) if 0 <= k - start < WINDOW else 0.0
        v = int(128 + s + rng.gauss(0, noise) + 0.5)
        out[k] = min(255, max(0, v))
    return bytes(out)


def _check_arrival(r, det):
    assert r.code in (dsp.ARRIVAL_OK, dsp.ARRIVAL_LOW_SNR, dsp.ARRIVAL_EDGE,
                      dsp.ARRIVAL_SHORT_FRAME)
    for v in (r.index, r.snr_db):
        assert math.isfinite(v)
    if r.code == dsp.ARRIVAL_OK:
        assert -det.window <= r.index <= det.n, r.index


@fuzz(60)
@given(frame=frames(), refine=st.sampled_from(dsp.REFINE), tracked=st.booleans(),
       lo=st.integers(-5, N), hi=st.integers(-5, N + 5))
def test_detect_any_frame(frame, refine, tracked, lo, hi):
    det = dsp.Detector(N, WINDOW, 20, 1, refine, 12.0, 0.5, 0.75, 30.0)
    _check_arrival(det.detect(frame, lo, hi, tracked), det)


numbers = st.one_of(st.floats(), st.integers(-10 ** 20, 10 ** 20), st.sampled_from(
    [0, -1, 1, 2, 125, 126, 1e6, 1e300, float("nan"), float("inf")]))


@fuzz(150)
@given(args=st.fixed_dictionaries({}, optional={
    "n": numbers, "window": numbers, "bin": numbers, "step": numbers,
    "refine": st.sampled_from(dsp.REFINE + ("x", "")), "min_snr_db": numbers,
    "phase_offset": numbers, "edge_fraction": numbers, "phase_min_snr_db": numbers}))
def test_detector_arguments_give_a_detector_or_a_value_error(args):
    if isinstance(args.get("n"), float) or isinstance(args.get("window"), float) or \
            isinstance(args.get("bin"), float) or isinstance(args.get("step"), float):
        args.update((k, int(v)) for k, v in list(args.items())
                    if k in ("n", "window", "bin", "step") and math.isfinite(v) and abs(v) < 1e9)
        if any(isinstance(args.get(k), float) for k in ("n", "window", "bin", "step")):
            return  # a float size is a TypeError from array(): the caller's type error
    try:
        det = dsp.Detector(**args)
    except ValueError as e:
        assert type(e) is ValueError and str(e)
        return
    assert det.n - det.window + 1 == len(det.mag2)


coord = st.one_of(st.floats(-5e3, 5e3), st.floats(), st.sampled_from(
    [0.0, 1e6, -1e6, 1e300, float("nan"), float("inf"), 10 ** 30]))
dist = st.one_of(st.floats(0, 1e4), st.floats(), st.sampled_from([0.0, -1.0, 1e6, 1e300]))


@fuzz(300)
@given(beacons=st.lists(st.tuples(coord, coord, st.one_of(st.just(0.0), coord)), max_size=6),
       data=st.data(), method=st.sampled_from(solve.METHODS),
       height=st.one_of(st.none(), coord), side=st.sampled_from([1, -1]))
def test_locate_any_input(beacons, data, method, height, side):
    d = data.draw(st.lists(dist, min_size=len(beacons), max_size=len(beacons)))
    f = solve.locate(beacons, d, method, height if method == "lsq" else None, side)
    assert f.reason in solve.REASONS and f.ok == (f.reason == "ok")
    for v in (f.x, f.y, f.z, f.residual_mm, f.gdop):
        assert math.isfinite(v), (f.reason, v)


@fuzz(300)
@given(pkt=st.one_of(st.binary(max_size=12), st.binary(min_size=8, max_size=8)))
def test_radio_decode_any_bytes(pkt):
    try:
        fields = radio.decode(pkt)
    except ValueError as e:
        assert str(e) in ("length", "crc", "command", "arg", "beacon")
        return
    assert radio.encode(*fields) == bytes(pkt[:8])


def _mp_cases(n, seed):
    """Frames, solver inputs and packets for both runtimes (floats JSON can carry: finite, or
    the strings "nan", "inf", "-inf")."""
    rng = random.Random(seed)
    special = [0.0, 1e6, -1e6, 1e300, "nan", "inf", "-inf", 1e-300]

    def num(lo, hi):
        return rng.choice(special) if rng.random() < 0.15 else rng.uniform(lo, hi)

    dets = []
    for k in range(n):
        frame = bytes(rng.randrange(256) for _ in range(N)) if k % 3 == 0 else bytes(
            min(255, max(0, int(128 + (rng.uniform(5, 120) * math.sin(2 * math.pi * j / 6.25)
                                       if 0 <= j - k % 250 < WINDOW else 0)
                                + rng.gauss(0, 4)))) for j in range(N))
        dets.append([frame.hex(), dsp.REFINE[k % len(dsp.REFINE)]])
    sols = []
    for k in range(n):
        m = rng.randrange(0, 6)
        b = [[num(-3e3, 3e3), num(-3e3, 3e3), 0.0 if k % 2 else num(-100, 100)]
             for _ in range(m)]
        d = [num(500, 5e3) for _ in range(m)]
        if k % 5 == 0:  # consistent ranges to a point below: fixes
            b = [[rng.uniform(-3e3, 3e3), rng.uniform(-3e3, 3e3), 0.0] for _ in range(m + 3)]
            t = (rng.uniform(-2e3, 2e3), rng.uniform(-2e3, 2e3), rng.uniform(1e3, 3e3))
            d = [math.dist(q, t) + rng.gauss(0, 1) for q in b]
        sols.append([b, d, solve.METHODS[k % 3], None if k % 4 or k % 3 else num(1e3, 3e3)])
    pkts = [bytes(rng.randrange(256) for _ in range(rng.choice([8, 8, 8, 7, 9]))).hex()
            for _ in range(n)]
    pkts += [radio.encode(rng.randrange(256), rng.randrange(1, 255), rng.randrange(65536),
                          1, rng.randrange(1, 65)).hex() for _ in range(n // 4)]
    return {"dets": dets, "sols": sols, "pkts": pkts}


_RUN = """
import json
from usloc import dsp, radio, solve

def f(v):
    return float(v) if isinstance(v, str) else v

def show(v):
    return "%.6e" % v

def lines(kind):
    with open(PATH + "." + kind) as fh:
        for line in fh:
            yield json.loads(line)

det = {}
for hexframe, refine in lines("dets"):
    if refine not in det:
        det[refine] = dsp.Detector(400, 125, 20, 1, refine, 12.0, 0.5, 0.75, 30.0)
    r = det[refine].detect(bytes.fromhex(hexframe))
    print("D", r.code, r.index_q8, r.snr2_q8)
for b, d, method, h in lines("sols"):
    x = solve.locate([[f(v) for v in p] for p in b], [f(v) for v in d], method,
                     None if h is None else f(h))
    print("S", x.reason, show(x.x), show(x.y), show(x.z), show(x.residual_mm))
for p in lines("pkts"):
    try:
        print("R", radio.decode(bytes.fromhex(p)))
    except ValueError as e:
        print("R", str(e))
"""


def test_micropython_agrees_on_any_input(tmp_path):
    cases = _mp_cases(scaled(120), 3)
    path = tmp_path / "cases"
    for kind, rows in cases.items():  # one case a line: the board's heap reads them one by one
        (tmp_path / ("cases." + kind)).write_text("".join(json.dumps(r) + "\n" for r in rows))
    code = "PATH = %r\n" % str(path) + _RUN
    got = run_micropython(code, timeout=600).strip().split("\n")
    want = []
    ns = {"PATH": str(path), "print": lambda *a: want.append(" ".join(str(v) for v in a))}
    exec(code, ns)
    assert len(got) == len(want) == len(cases["dets"]) + len(cases["sols"]) + len(cases["pkts"])
    for g, w in zip(got, want):
        if g[0] == "S":  # floats: the same reason, coordinates within 1e-6 relative
            gs, ws = g.split(), w.split()
            assert gs[1] == ws[1], (g, w)
            for a, b in zip(gs[2:], ws[2:]):
                assert math.isfinite(float(a)) and abs(float(a) - float(b)) <= \
                    1e-6 * max(1.0, abs(float(b))), (g, w)
        else:
            assert g == w, (g, w)
    assert sum(w.startswith("S ok") for w in want) > 5  # some inputs make fixes
