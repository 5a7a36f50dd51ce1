"""The tag's MicroPython computes in float32 (the STM32 port's single-precision floats). Here the
solver runs with numpy float32 scalars for every input and a float32 square root, so each
operation rounds to float32 as on the board, and must stay within 0.5 mm of the truth."""
import math

import numpy as np
import pytest

from usloc import site, solve

F = np.float32


def f32_sqrt(v):
    return F(np.sqrt(F(v)))


@pytest.fixture
def float32_solver(monkeypatch):
    monkeypatch.setattr(solve, "sqrt", f32_sqrt)


def as_f32(seq):
    return [F(v) for v in seq]


@pytest.mark.parametrize("method, height", [("lsq", None), ("lsq", 2720.0), ("closed", None),
                                            ("three_frame", None)])
def test_float32_error_under_half_a_millimetre_on_the_paper_grid(float32_solver, method, height):
    s = site.preset("paper")
    beacons = [tuple(as_f32(b)) for b in s.positions()]
    worst = 0.0
    for name, x, y in s.grid:
        truth = (x, y, 2720.0)
        d = as_f32(math.dist(truth, b) for b in s.positions())
        f = solve.locate(beacons, d, method=method,
                         height_mm=None if height is None else F(height))
        assert f.ok, (name, f)
        # the emulation really ran in float32
        assert isinstance(f.x, np.float32) and isinstance(f.y, np.float32)
        worst = max(worst, max(abs(float(a) - b) for a, b in zip(f.xyz(), truth)))
    assert worst < 0.005  # measured 0.0007 mm; the bound is 0.5


def test_float32_wider_site(float32_solver):
    # a 12 m x 9 m hall with 4.5 m ceiling: coordinates far from the origin, in float32
    beacons = [(10000.0, 20000.0, 0.0), (22000.0, 20000.0, 0.0), (16000.0, 29000.0, 0.0),
               (22000.0, 29000.0, 0.0)]
    for p in [(12000.0, 21000.0, 4200.0), (20500.0, 28000.0, 4300.0)]:
        d = as_f32(math.dist(p, b) for b in beacons)
        f = solve.locate([tuple(as_f32(b)) for b in beacons], d)
        assert f.ok and max(abs(float(a) - b) for a, b in zip(f.xyz(), p)) < 0.5
