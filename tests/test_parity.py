"""The same usloc source on the MicroPython unix port and on CPython: identical DSP integers,
solver floats within 1e-9 relative (both are IEEE doubles on the desktop; the board's float32 is
covered by test_solve_float32.py). The MicroPython side runs the viper kernels as machine code."""
import math
import struct

import numpy as np
import pytest

from conftest import run_micropython
from usloc import dsp, site, solve
from synth import burst, noise, uniform
from test_dsp_int32 import worst_frames

MODES = dsp.REFINE


def frames():
    out = [burst(1200.3, amp=40), burst(777.77, amp=25, noise_lsb=4, seed=3),
           burst(2000.1, amp=3, noise_lsb=1, seed=5), burst(-20.0, amp=40), burst(333.3, amp=300),
           noise(std=5, seed=6), uniform(seed=7), burst(900.25, amp=30, tone=(32e3, 30), seed=8)]
    out += list(worst_frames().values())
    return out


MP_DSP = r"""
import array
from usloc import dsp
dets = [dsp.Detector(refine=m) for m in %r] + [dsp.Detector(step=62, refine="none")]
with open(%r, "rb") as f:
    data = f.read()
out = open(%r, "wb")
for k in range(len(data) // 2700):
    frame = data[k * 2700:(k + 1) * 2700]
    for det in dets:
        r = det.detect(frame)
        print(k, r.peak, r.index_q8, r.coarse_q8, r.peak2, r.floor2, r.snr2_q8, r.shift, r.dc_q8,
              r.code)
    out.write(det.mag2)
out.close()
# proof that the kernels are viper machine code here: a viper int argument is a machine word,
# so 2^64 + 16 arrives as 16 (plain Python would take the square root of 2^64 + 16)
print("viper", dsp.isqrt(2 ** 64 + 16))
"""


def test_dsp_integers_identical(tmp_path):
    fr = frames()
    (tmp_path / "frames.bin").write_bytes(b"".join(bytes(f) for f in fr))
    out = run_micropython(MP_DSP % (MODES, str(tmp_path / "frames.bin"),
                                    str(tmp_path / "mag2.bin")))
    lines = out.split("\n")
    assert lines[-2] == "viper 4"
    dets = [dsp.Detector(refine=m) for m in MODES] + [dsp.Detector(step=62, refine="none")]
    expect = []
    mag2 = b""
    for k, f in enumerate(fr):
        for det in dets:
            r = det.detect(bytes(f))
            expect.append("%d %d %d %d %d %d %d %d %d %d" % (
                k, r.peak, r.index_q8, r.coarse_q8, r.peak2, r.floor2, r.snr2_q8, r.shift, r.dc_q8,
                r.code))
        mag2 += bytes(det.mag2)
    assert lines[:-2] == expect
    assert (tmp_path / "mag2.bin").read_bytes() == mag2
    # the frames cover every outcome
    codes = {int(e.split()[-1]) for e in expect}
    assert {dsp.ARRIVAL_OK, dsp.ARRIVAL_LOW_SNR, dsp.ARRIVAL_EDGE} <= codes


MP_SOLVE = r"""
import struct
from usloc import solve
B = %r
with open(%r) as f:
    for line in f:
        h, method = line.split()
        d = struct.unpack("<3d", bytes.fromhex(h))
        height = None
        if method == "lsq25":
            method, height = "lsq", 2720.0
        r = solve.locate(B, d, method=method, height_mm=height)
        print(struct.pack("<6d", r.x, r.y, r.z, r.residual_mm, r.gdop,
                          1.0 if r.ok else 0.0).hex(), r.reason)
"""


def test_solver_floats_agree(tmp_path):
    s = site.preset("paper")
    beacons = s.positions()
    rng = np.random.default_rng(1)
    cases = []
    for name, x, y in s.grid:
        for rep in range(2):
            d = [math.dist((x, y, 2720.0), b) + rng.normal(0, 3.0) for b in beacons]
            for method in ("lsq", "closed", "three_frame", "lsq25"):
                cases.append((d, method))
    cases.append(([100.0, 100.0, 100.0], "lsq"))  # no intersection
    (tmp_path / "ranges.txt").write_text("".join("%s %s\n" % (struct.pack("<3d", *d).hex(), m)
                                                 for d, m in cases))
    out = run_micropython(MP_SOLVE % (beacons, str(tmp_path / "ranges.txt"))).split("\n")[:-1]
    assert len(out) == len(cases)
    for (d, method), line in zip(cases, out):
        h, reason = line.split()
        got = struct.unpack("<6d", bytes.fromhex(h))
        height = 2720.0 if method == "lsq25" else None
        r = solve.locate(beacons, d, method=method.replace("lsq25", "lsq"), height_mm=height)
        assert reason == r.reason
        want = (r.x, r.y, r.z, r.residual_mm, r.gdop, 1.0 if r.ok else 0.0)
        for g, w in zip(got, want):
            assert g == pytest.approx(w, rel=1e-9, abs=1e-9), (method, got, want)
