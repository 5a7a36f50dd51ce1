"""usloc.dsp against a numpy FFT reference and against the physics of synthesized bursts."""
import math

import numpy as np
import pytest
from numpy.lib.stride_tricks import sliding_window_view

from usloc import dsp
from synth import burst, noise, uniform

N, K = 125, 20


def reference_magnitudes(frame):
    """|FFT(x[i:i+125])[20]| at every window start i (float64 numpy)."""
    return np.abs(np.fft.fft(sliding_window_view(frame.astype(float), N), axis=1)[:, K])


def error_bound(frame, shift):
    """Worst-case |usloc - exact| per window, in LSB. Twiddles: each quantised entry is off by
    |dw_m| <= 1/W of a sample's weight, and because the tables sum to zero the error is
    sum_m (x_m - c) dw_m for any constant c: bounded by sum |x - window mean| * max|dw| / W.
    Storage: re and im are shifted right by `shift` (floor), so the stored magnitude is off by at
    most sqrt(2) * 2^shift / W."""
    c, s = dsp.twiddles(N, K)
    m = np.arange(N)
    dw = np.max(np.hypot(np.array(c) - dsp.W * np.cos(2 * np.pi * K * m / N),
                         np.array(s) - dsp.W * np.sin(2 * np.pi * K * m / N)))
    assert dw <= math.sqrt(2)
    win = sliding_window_view(frame.astype(float), N)
    dev = np.abs(win - win.mean(axis=1, keepdims=True)).sum(axis=1)
    return dev * dw / dsp.W + math.sqrt(2) * 2 ** shift / dsp.W + 1e-9


FRAMES = {
    "clean_burst": burst(1200.3, amp=40),
    "noisy_burst": burst(777.77, amp=25, noise_lsb=4, seed=3),
    "full_scale_clipped": burst(1500.5, amp=200, noise_lsb=2, seed=4),
    "weak_burst": burst(2000.1, amp=3, noise_lsb=1, seed=5),
    "noise": noise(std=5, seed=6),
    "uniform_random": uniform(seed=7),
    "tone_interference": burst(900.25, amp=30, tone=(32e3, 30), seed=8),
}


@pytest.mark.parametrize("name", sorted(FRAMES))
def test_sliding_magnitude_equals_fft_everywhere(name):
    frame = FRAMES[name]
    det = dsp.Detector()
    det.detect(bytes(frame))
    ours = np.array(det.magnitudes())
    ref = reference_magnitudes(frame)
    assert ours.shape == ref.shape == (2700 - N + 1,)
    err = np.abs(ours - ref)
    bound = error_bound(frame, det.result.shift)
    assert np.all(err <= bound), (name, float(np.max(err - bound)))
    # and the bound is tight enough to mean something: under 2 LSB-units, and under 0.2 % of the
    # frame's largest magnitude (the adaptive shift spends the 32 bits on the frame's own range)
    assert np.max(bound) < 2.0
    assert np.max(err) < 2e-3 * np.max(ref)


def test_dc_is_rejected_exactly():
    a = burst(1000.4, amp=30, dc=100.0)
    b = burst(1000.4, amp=30, dc=160.0)
    da, db = dsp.Detector(), dsp.Detector()
    ra, rb = da.detect(bytes(a)), db.detect(bytes(b))
    assert list(da.mag2) == list(db.mag2)
    assert ra.index_q8 == rb.index_q8
    assert ra.dc == pytest.approx(b.mean() - 60.0, abs=0.01)


@pytest.mark.parametrize("refine", ["phase", "edge_phase"])
@pytest.mark.parametrize("amp", [8.0, 40.0, 110.0])
def test_phase_refined_arrival_within_quarter_sample(amp, refine):
    det = dsp.Detector(refine=refine)
    for j, onset in enumerate(np.linspace(130.0, 2450.0, 23) + np.linspace(0, 0.96, 23)):
        r = det.detect(bytes(burst(onset, amp=amp)))
        assert r.ok, (onset, r)
        assert abs(r.index - onset) <= 0.25, (onset, r.index)


def test_phase_refined_arrival_with_noise_and_interference():
    det = dsp.Detector(refine="phase")
    errs = []
    for j, onset in enumerate(np.linspace(300.0, 2300.0, 15) + 0.37 * np.arange(15)):
        r = det.detect(bytes(burst(onset, amp=30, noise_lsb=3, tone=(32e3, 20), seed=j)))
        assert r.ok
        errs.append(r.index - onset)
    assert np.max(np.abs(errs)) <= 0.25


def test_edge_and_phase_fallback():
    onset = 1500.3
    frame = bytes(burst(onset, amp=40, noise_lsb=1, seed=2))
    # an ideal burst's magnitude rises linearly over one window: its half-height is N/2 before
    # the onset, so the edge estimate is the onset (to the sampling ripple of the slope)
    edge = dsp.Detector(refine="edge").detect(frame)
    assert edge.ok and abs(edge.index - onset) < 1.5  # ripple up to 1.14 noiseless, + noise
    # below phase_min_snr_db the phase modes give coarse + phase_offset, not the phase
    r = dsp.Detector(refine="edge_phase", phase_offset=1.5, phase_min_snr_db=90.0).detect(frame)
    assert r.index_q8 == edge.index_q8 + 384 and r.coarse_q8 == edge.index_q8
    r = dsp.Detector(refine="edge_phase", phase_offset=1.5).detect(frame)
    assert abs(r.index - onset) < 0.25 and r.coarse_q8 == edge.index_q8
    # no rising edge inside the gate: the burst's edge lies before lo
    r = dsp.Detector(refine="edge").detect(frame, lo=1490, hi=1600)
    assert not r.ok and r.reason == "edge"


def test_parabola_and_argmax():
    onset = 1234.6
    frame = bytes(burst(onset, amp=40))
    # samples of a burst starting at 1234.6 are 1235..1359: the full window starts at 1235
    r = dsp.Detector(refine="none").detect(frame)
    assert r.peak == 1235 and r.index == 1235.0
    r = dsp.Detector(refine="parabola").detect(frame)
    assert r.peak == 1235 and abs(r.index - onset) < 1.0
    # the paper's evaluation: one window every N/2 = 62 samples, integer argmax
    r = dsp.Detector(step=62, refine="none").detect(frame)
    assert r.peak % 62 == 0 and abs(r.peak - onset) <= 31 and r.index == r.peak
    with pytest.raises(ValueError):  # a refinement needs every window
        dsp.Detector(step=62, refine="phase")


def test_snr_matches_theory():
    # burst A sin: |Y| = A N / 2; white noise std s (plus rounding, 1/12 LSB^2):
    # rms |Y| = s sqrt(N)
    amp, std = 40.0, 3.0
    r = dsp.Detector().detect(bytes(burst(1800.2, amp=amp, noise_lsb=std, seed=11)))
    expect_db = 20 * math.log10((amp * N / 2) / (math.sqrt(std ** 2 + 1 / 12) * math.sqrt(N)))
    assert r.snr_db == pytest.approx(expect_db, abs=1.0)
    assert r.magnitude == pytest.approx(amp * N / 2, rel=0.03)
    assert r.noise == pytest.approx(math.sqrt((std ** 2 + 1 / 12) * N), rel=0.1)


def test_twiddles_are_the_same_in_float32():
    # the board computes the tables in float32: with every math function rounded to float32
    # (numpy float32 scalars), the integers must be the ones CPython's doubles give
    import types
    f32 = types.SimpleNamespace(pi=np.float32(math.pi), floor=lambda v: np.floor(np.float32(v)),
                                cos=lambda v: np.cos(np.float32(v)),
                                sin=lambda v: np.sin(np.float32(v)))
    want = dsp.twiddles(N, K)
    real = dsp.math
    try:
        dsp.math = f32
        got = dsp.twiddles(N, K)
    finally:
        dsp.math = real
    assert [list(map(int, t)) for t in got] == [list(t) for t in want]
    # and the margin that makes it so: no exact value within 0.01 of a rounding boundary
    m = np.arange(N)
    for f in (np.cos, np.sin):
        v = dsp.W * f(2 * np.pi * ((K * m) % N) / N)
        assert np.min(np.abs(v - np.floor(v) - 0.5)) > 0.01


def test_no_arrival_reasons():
    det = dsp.Detector(min_snr_db=12.0)
    r = det.detect(bytes(noise(std=4, seed=2)))
    assert not r.ok and r.reason == "low_snr" and r.snr_db < 12.0
    r = det.detect(bytes(2700 * [128]))  # a flat frame is no arrival, not one at the edge
    assert not r.ok and r.reason == "low_snr"
    r = det.detect(bytes(burst(-40.0, amp=40)))  # started before the capture
    assert not r.ok and r.reason == "edge" and r.peak == 0
    r = det.detect(bytes(burst(2640.0, amp=40)))  # runs past the end of the frame
    assert not r.ok and r.reason == "edge" and r.peak == 2700 - N
    r = det.detect(bytes(burst(1000.0, amp=40))[:2000])
    assert not r.ok and r.reason == "short_frame"
    # a gate that excludes the burst finds no arrival inside it
    r = det.detect(bytes(burst(1000.0, amp=40, noise_lsb=2)), lo=1400, hi=2000)
    assert not r.ok and r.peak >= 1400


def test_gate_finds_the_burst_inside_it():
    frame = burst(1000.3, amp=40, noise_lsb=2)
    frame[1800:1925] = burst(0.0, amp=60, n=125)  # a stronger echo later
    # (the first burst lies in the echo's noise region and lowers its SNR to ~17 dB: let the
    # phase refine it anyway)
    det = dsp.Detector(refine="phase", phase_min_snr_db=10.0)
    assert abs(det.detect(bytes(frame)).index - 1800.0) < 0.25
    r = det.detect(bytes(frame), lo=900, hi=1100)
    assert r.ok and abs(r.index - 1000.3) < 0.25


def test_input_types_agree():
    f = burst(1500.9, amp=20, noise_lsb=2)
    import array
    det = dsp.Detector(refine="phase")
    got = set()
    for frame in (bytes(f), bytearray(f), array.array("B", f.tobytes())):
        r = det.detect(frame)
        got.add((r.index_q8, r.peak2, r.floor2))
    assert len(got) == 1


def test_arrival_convenience_matches_detector():
    f = bytes(burst(1400.2, amp=20, noise_lsb=2))
    a = dsp.arrival(f, refine="phase")
    b = dsp.Detector(refine="phase").detect(f)
    assert ((a.index_q8, a.peak2, a.floor2, a.snr2_q8, a.ok)
            == (b.index_q8, b.peak2, b.floor2, b.snr2_q8, b.ok))
