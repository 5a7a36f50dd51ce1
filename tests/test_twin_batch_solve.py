"""batch_solve answers the same as usloc.solve, row by row, on campaign-like ranges."""
import math

import numpy as np
import pytest
from usloc import site, solve

from usloc_desktop.analysis import batch_solve


def rows(seed=0):
    s = site.preset("paper")
    rng = np.random.default_rng(seed)
    out = []
    for name, x, y in s.grid:
        for _ in range(6):
            out.append([math.dist((x, y, 2720.0), b) + rng.normal(0, 3.0) for b in s.positions()])
    out += [[100.0, 100.0, 100.0], [3000.0, float("nan"), 3000.0], [3000.0, -1.0, 3000.0],
            [500.0, 3000.0, 3000.0], [2720.0, 3264.0, 3152.0]]
    return s.positions(), np.array(out)


# tags whose normal matrix is singular for the core (solve.DEGENERATE_RATIO): far above the
# beacons (every direction the same) or in their plane (no z information)
DEGENERATE_TAGS = [(900.0, 500.0, 200000.0), (900.0, 500.0, 0.5), (300.0, 800.0, 0.0),
                   (1200.0, 300.0, 500000.0)]


def _agree(beacons, d, method):
    """Rows of batch_solve against usloc.solve, one by one; the core's fixes."""
    xyz, ok = batch_solve.locate(beacons, d, method=method)
    fixes = []
    for i, row in enumerate(d):
        f = solve.locate(beacons, [float(v) for v in row], method=method)
        assert ok[i] == f.ok, (i, row, f.reason)
        if f.ok:
            assert np.max(np.abs(xyz[i] - f.xyz())) < 1e-6, (i, xyz[i], f)
        else:
            assert not xyz[i].any()
        fixes.append(f)
    return fixes


@pytest.mark.parametrize("method", ["lsq", "three_frame"])
def test_batch_equals_core(method):
    beacons, d = rows()
    xyz, ok = batch_solve.locate(beacons, d, method=method)
    agree = 0
    for i, row in enumerate(d):
        f = solve.locate(beacons, [float(v) for v in row], method=method)
        assert ok[i] == f.ok, (i, row, f)
        if f.ok:
            assert np.max(np.abs(xyz[i] - f.xyz())) < 1e-6, (i, xyz[i], f)
            agree += 1
    assert agree >= 150 and not ok[-5:-1].any()


def test_four_beacons_lsq():
    beacons = [(0, 0, 0), (4000, 0, 300), (0, 3000, -200), (4000, 3000, 100)]
    pts = [(1000, 1000, 2500), (3500, 2900, 1800), (2000, 1500, 2600)]
    d = np.array([[math.dist(p, b) for b in beacons] for p in pts])
    xyz, ok = batch_solve.locate(beacons, d)
    assert ok.all() and np.max(np.abs(xyz - np.array(pts, dtype=float))) < 0.01


@pytest.mark.parametrize("method", ["lsq", "three_frame"])
def test_degenerate_rows_as_the_core(method):
    beacons = site.preset("paper").positions()
    good = [(900.0, 500.0, 2720.0), (1500.0, 750.0, 2720.0)]
    d = np.array([[math.dist(p, b) for b in beacons] for p in DEGENERATE_TAGS + good])
    fixes = _agree(beacons, d, method)
    reasons = [f.reason for f in fixes[:len(DEGENERATE_TAGS)]]
    # exactly in the plane, three_frame's z^2 may round below 0 first: no_intersection
    assert reasons[:2] + reasons[3:] == ["degenerate"] * 3
    assert reasons[2] in ("degenerate", "no_intersection")
    assert all(f.ok for f in fixes[len(DEGENERATE_TAGS):])


def test_four_beacons_three_frame_as_the_core():
    # the core's three frames take the first three beacons (and its residual all four); the
    # batch's three-beacon formula would average something else
    beacons = [(0, 0, 0), (4000, 0, 300), (0, 3000, -200), (4000, 3000, 100)]
    rng = np.random.default_rng(3)
    pts = [(1000, 1000, 2500), (3500, 2900, 1800), (2000, 1500, 2600), (500, 2500, 2200)]
    d = np.array([[math.dist(p, b) + rng.normal(0, 2.0) for b in beacons]
                  for p in pts for _ in range(3)])
    # ranges from (near) the beacons' centroid: there the centroid's residual is small, so a
    # batch that answered the centroid would pass it as ok
    cen = np.mean(np.array(beacons, dtype=float), axis=0)
    d = np.vstack([d, [[math.dist(cen + (dx, 0, 0), b) for b in beacons]
                       for dx in (0.0, 5.0, 20.0)]])
    fixes = _agree(beacons, d, "three_frame")
    assert all(f.ok for f in fixes[:12])
    # and they are fixes near the tag, not the beacons' centroid
    xyz = np.array([f.xyz() for f in fixes[:12]])
    assert np.max(np.abs(xyz - np.repeat(np.array(pts, dtype=float), 3, axis=0))) < 60.0
