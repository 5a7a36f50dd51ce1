"""The viper kernels run on a 32-bit Cortex-M4, where a machine int wraps at 2^31 silently, while
the unix port (64-bit) and CPython never overflow. So every intermediate of the board's integer
pipeline is recomputed here in int64 numpy, from the tables and the algorithm's definition, on
the frames that make those intermediates largest, and must fit the board's words: int32 for the
kernels, a 31-bit MicroPython small int (< 2^30) for what reaches Python (else it would allocate).
A change of W, of the tables' bias or of the shift rule that overflows fails here."""
import numpy as np
import pytest

from usloc import dsp
from synth import burst

N = 125
INT32 = 2 ** 31
SMALL = 2 ** 30


def tables():
    c, s = dsp.twiddles(N, 20)
    return np.array(c, dtype=np.int64), np.array(s, dtype=np.int64)


def worst_frames():
    c, s = tables()
    idx = np.arange(2700) % N
    out = {}
    # x = 255 where the weight is positive, 0 elsewhere: the largest |re| (or |im|) possible
    out["max_re"] = np.where(c[idx] > 0, 255, 0).astype(np.uint8)
    out["max_im"] = np.where(s[idx] > 0, 255, 0).astype(np.uint8)
    out["min_re"] = np.where(c[idx] < 0, 255, 0).astype(np.uint8)
    phase = 2 * np.pi * 40e3 * (np.arange(2700) + 0.5) / 250e3
    out["square_40k"] = np.where(np.sin(phase) > 0, 255, 0).astype(np.uint8)
    out["clipped_burst"] = burst(1000.0, amp=400)
    out["steps"] = np.repeat([0, 255], 1350).astype(np.uint8)
    return out


def intermediates(frame, shift):
    """int64 values of everything _sliding computes: window sums re, im (== the recurrence), the
    update products d * w, the shifted parts and the stored squared magnitude."""
    c, s = tables()
    x = frame.astype(np.int64)
    m = np.arange(len(x)) % N
    cre = np.concatenate([[0], np.cumsum(x * c[m])])
    cim = np.concatenate([[0], np.cumsum(x * s[m])])
    re = cre[N:] - cre[:-N]
    im = cim[N:] - cim[:-N]
    d = x[N:] - x[:-N]
    prod = np.concatenate([d * c[m[:-N]], d * s[m[:-N]]])
    a, b = re >> shift, im >> shift
    return re, im, prod, a * a + b * b


@pytest.mark.parametrize("name", sorted(worst_frames()))
def test_kernel_intermediates_fit_32_bits(name):
    frame = worst_frames()[name]
    det = dsp.Detector(refine="phase")
    r = det.detect(bytes(frame))
    re, im, prod, mag2 = intermediates(frame, r.shift)
    # the kernel computed exactly these integers
    assert np.array_equal(np.array(det.mag2, dtype=np.int64), mag2)
    # the bias table trick: stored entries fit 16 bits unsigned
    assert all(0 <= v < 65536 for v in det.cos_t) and all(0 <= v < 65536 for v in det.sin_t)
    # the first window is summed with products v * w, v <= 255
    assert np.max(np.abs(re)) < INT32 and np.max(np.abs(im)) < INT32
    assert np.max(np.abs(re)) + 255 * (dsp.W + 1) < INT32  # re + one update, before it is stored
    assert np.max(np.abs(prod)) < INT32
    assert np.max(mag2) < SMALL
    # the shift rule's bound really bounds |Y|, so no other frame can exceed these
    bound = (N * (int(frame.max()) - int(frame.min())) * (dsp.W + 2)) >> 1
    assert np.max(np.hypot(re, im)) <= bound
    assert bound < INT32
    # what Python gets back: small ints
    for v in (r.peak2, r.floor2, r.snr2_q8, r.index_q8, r.dc_q8):
        assert 0 <= v < SMALL


def test_worst_case_reaches_most_of_the_range():
    # the test frames do exercise the top of the range: |re| within a factor 2 of the bound
    frame = worst_frames()["max_re"]
    re, im, prod, mag2 = intermediates(frame, 0)
    bound = (N * 255 * (dsp.W + 2)) >> 1
    assert np.max(np.abs(re)) > bound / 2.5


def test_the_limits_keep_the_board_words():
    # the largest frame and window usloc.dsp accepts, against its 32-bit arithmetic
    n, nw = dsp.MAX_SAMPLES, dsp.MAX_WINDOW
    assert (nw * 255 * (dsp.W + 2)) >> 1 < SMALL  # the shift rule's bound, returned to Python
    assert (n * 255) << 8 < SMALL  # dc_q8
    cnt = n - 2 + 1  # windows of the largest frame with the smallest window
    assert cnt * 0xFFFF < INT32 and cnt * (SMALL >> 16) < INT32  # _mean's two half sums
    assert ((cnt - 1) << 16) + cnt * 0xFFFF < INT32  # _mean's remainder step
    assert 256 * 10 ** (dsp.MAX_SNR_DB / 10) < (1 << 29)  # thresholds below the SNR clip


def test_helper_kernels_at_their_limits():
    # _mean of 2576 values just under 2^30 (16-bit halves keep the sum in 32 bits)
    import array
    top = SMALL - 1
    mag2 = array.array("i", [top] * 2576)
    assert dsp._mean(mag2, 0, 2576) == top
    mag2 = array.array("i", [top, 0] * 1288)
    assert dsp._mean(mag2, 0, 2576) == top // 2
    # the ratio's intermediates: (r << 8) with r < den < 2^22
    assert dsp._ratio_q8(top, 1) == 1 << 29  # clipped
    assert dsp._ratio_q8(top, top) == 256
    # (2^30 - 2) / (2^29) * 256 = 511.99.. -> 511
    assert dsp._ratio_q8(top - 1, (top >> 1) + 1) == 511
    assert dsp.isqrt(top) == 32767
    assert dsp._vertex_q8(32767 - 200, 32767, 32767 - 100) == 128 * 100 // 300
