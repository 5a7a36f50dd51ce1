"""usloc.sound_scale: the speed of sound's scale from a tag at a known height, against numpy's
least squares of the linearised ranges, against the scale put into the ranges, and on the
MicroPython unix port (the same numbers, no heap kept)."""
import math

import numpy as np
import pytest
from conftest import run_micropython
from usloc import solve
from usloc.sound_scale import HeightScale

PAPER = [(0.0, 0.0, 0.0), (1800.0, 0.0, 0.0), (900.0, 1500.0, 0.0)]
FOUR = PAPER + [(2700.0, 1500.0, 30.0)]
H = 2720.0


def _lstsq_scale(beacons, d, x, y):
    """numpy: (dx, dy, s) minimising |[u_x u_y rho] (dx, dy, s) - (d - rho)| at (x, y, H)."""
    b = np.array(beacons)
    e = np.array([x, y, H]) - b
    rho = np.linalg.norm(e, axis=1)
    a = np.column_stack([e[:, 0] / rho, e[:, 1] / rho, rho])
    return np.linalg.lstsq(a, np.asarray(d) - rho, rcond=None)[0][2]


@pytest.mark.parametrize("beacons", [PAPER, FOUR], ids=["3 beacons", "4 beacons"])
def test_step_is_numpys_least_squares_of_the_linearised_ranges(beacons):
    rng = np.random.default_rng(5)
    sc = HeightScale(H)
    for _ in range(50):
        x, y = rng.uniform(-300, 2100), rng.uniform(-250, 1750)
        d = [math.dist((x, y, H), b) * rng.uniform(0.98, 1.02) + rng.normal(0, 2)
             for b in beacons]
        fx, fy = x + rng.normal(0, 20), y + rng.normal(0, 20)
        assert sc.step(beacons, d, len(beacons), fx, fy) == pytest.approx(
            _lstsq_scale(beacons, d, fx, fy), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("height", [False, True], ids=["3-D fixes", "2.5-D fixes"])
def test_the_filter_finds_the_scale_put_into_the_ranges(height):
    # the air 2.4 C warmer than at calibration: ranges 0.41 % short, 0.5 mm of noise each
    k_true = 0.9959
    rng = np.random.default_rng(1)
    sc = HeightScale(H, span=256)
    ks = []
    for i in range(600):
        p = (rng.uniform(300, 1500), rng.uniform(-250, 1250), H)
        d = [math.dist(p, b) * k_true + rng.normal(0, 0.5) for b in PAPER]
        d = [v / sc.k for v in d]
        f = solve.locate(PAPER, d, height_mm=H if height else None)
        assert f.ok
        assert sc.update(PAPER, d, 3, f.x, f.y)
        ks.append(sc.k)
    assert sc.n == 256
    # 0.5 mm over ~3 m a range: 2e-4 a fix, averaged over 256
    assert abs(ks[-1] - k_true) < 3e-5
    assert max(abs(v - k_true) for v in ks[300:]) < 5e-5
    # after the filter the fixes lie at the known height again (a 12 mm error before)
    d = [math.dist((900.0, 500.0, H), b) * k_true / sc.k for b in PAPER]
    assert solve.locate(PAPER, d).z == pytest.approx(H, abs=0.15)


def test_bad_fixes_and_geometries_are_left_out():
    sc = HeightScale(H, max_step=0.02)
    p = (900.0, 500.0, H)
    d = [math.dist(p, b) * 1.03 for b in PAPER]  # 3 %: a slip or an echo, not the air
    assert sc.step(PAPER, d, 3, 900.0, 500.0) == pytest.approx(0.03, abs=1e-12)
    assert not sc.update(PAPER, d, 3, 900.0, 500.0)
    assert (sc.k, sc.n) == (1.0, 0)
    assert sc.step(PAPER, d, 2, 900.0, 500.0) is None  # two ranges: a scale and x, y unknown
    line = [(0.0, 0.0, 0.0), (900.0, 0.0, 0.0), (1800.0, 0.0, 0.0)]
    # beacons in a line and the tag under it: y and the scale cannot be told apart
    assert sc.step(line, [math.dist((600.0, 0.0, H), b) for b in line], 3, 600.0, 0.0) is None
    d = [math.dist(p, b) * 1.01 for b in PAPER]
    assert sc.update(PAPER, d, 3, 900.0, 500.0)
    assert sc.n == 1 and sc.k == sc.s + 1.0 and sc.s == pytest.approx(0.01, abs=1e-12)


MP_RUN = r"""
import gc
from usloc.sound_scale import HeightScale
B = [(0.0, 0.0, 0.0), (1800.0, 0.0, 0.0), (900.0, 1500.0, 0.0)]
rows = []
with open(%r) as fh:
    for line in fh:
        rows.append([float(v) for v in line.split()])
sc = HeightScale(%r, span=64)

def go(sc, rows):
    for k in range(len(rows)):
        r = rows[k]
        sc.update(B, r, 3, r[3], r[4])

go(sc, rows)
print(repr(sc.k), sc.n)

def heap(sc, rows):
    gc.collect()
    a = gc.mem_alloc()
    gc.disable()
    go(sc, rows)
    b = gc.mem_alloc()
    gc.enable()
    gc.collect()
    return b - a, gc.mem_alloc() - a

# net: the least of 3 rounds. A block kept by every round is a leak; one round's 32 B was seen
# with the checkout at another path (a stale word the conservative collector took for a pointer)
gross, net = heap(sc, rows)
for _ in range(2):
    net = min(net, heap(sc, rows)[1])
print(gross, net)
"""


def test_micropython_gives_the_same_scale_and_keeps_no_heap(tmp_path):
    rng = np.random.default_rng(3)
    rows = []
    for _ in range(200):
        x, y = rng.uniform(300, 1500), rng.uniform(-250, 1250)
        rows.append([math.dist((x, y, H), b) * 1.004 + rng.normal(0, 1) for b in PAPER]
                    + [x + rng.normal(0, 2), y + rng.normal(0, 2)])
    path = tmp_path / "fixes.txt"
    path.write_text("".join(" ".join(repr(v) for v in r) + "\n" for r in rows))
    out = run_micropython(MP_RUN % (str(path), H)).split("\n")
    sc = HeightScale(H, span=64)
    for r in rows:
        sc.update(PAPER, r, 3, r[3], r[4])
    k, n = out[0].split()
    assert float(k) == pytest.approx(sc.k, rel=1e-12) and int(n) == sc.n == 64
    gross, net = (int(v) for v in out[1].split())
    # net: nothing kept; gross: the unix port's boxed doubles (the tag's floats are in the
    # object word, MICROPY_OBJ_REPR_C: none)
    assert net == 0, (gross, net)
    print("HeightScale.update on the MicroPython unix port: %d B gross over 200 fixes, %d net"
          % (gross, net))
