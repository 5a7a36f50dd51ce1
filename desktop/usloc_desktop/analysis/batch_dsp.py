"""usloc.dsp.Detector in numpy, over a batch of frames: the same integers, row by row.

The twin's campaign pushes thousands of frames through the tag's DSP; the board's code (pure
Python on CPython) takes milliseconds a frame, this takes microseconds. It is not a second
algorithm: every step (zero-sum twiddles, adaptive shift, floor-mean, Q8 ratio, parabola vertex,
CORDIC phase) repeats usloc.dsp's integer arithmetic, and tests/test_twin_batch_dsp.py checks
that every field equals usloc.dsp's on rendered frames."""
import functools
import math

import numpy as np
from usloc import dsp
from usloc.site import CAPTURE_DEFAULTS as _CAP

# usloc.dsp's own limits (private there): (|Y| >> shift) <= _MAG2_LIMIT keeps the squared
# magnitude < 2^30; the SNR power ratio x256 clips at _CLIP_Q8 (~63 dB)
_MAG2_LIMIT = 32000
_CLIP_Q8 = 1 << 29


class Arrivals:
    """Per-row arrival fields, as arrays (same names and units as usloc.dsp.Arrival)."""

    def __init__(self, **fields):
        self.__dict__.update(fields)

    @property
    def index(self):
        return self.index_q8 / 256.0

    @property
    def ok(self):
        return self.code == dsp.ARRIVAL_OK

    @property
    def snr_db(self):
        return 10 * np.log10(np.maximum(self.snr2_q8, 1) / 256.0)


@functools.lru_cache(maxsize=8)
def _twiddles(window, bin):
    """usloc.dsp.twiddles, made once per table (pure Python: a campaign makes many Spectra)."""
    return dsp.twiddles(window, bin)


@functools.lru_cache(maxsize=8)
def _tiled_twiddles(window, bin, n):
    """The (cos, sin) tables repeated over n samples, int32 (sample m's twiddle is m mod N)."""
    reps = -(-n // window)
    out = tuple(np.tile(np.array(tw, dtype=np.int32), reps)[:n] for tw in _twiddles(window, bin))
    for a in out:
        a.setflags(write=False)  # shared by every Spectrum
    return out


def _isqrt(v):
    s = np.floor(np.sqrt(v.astype(np.float64))).astype(np.int64)
    s -= (s * s > v)
    s += ((s + 1) * (s + 1) <= v)
    return s


def _floordiv_signed_q7(num, den):
    # ((|num| << 7) // den) with num's sign, as dsp._vertex_q8 writes it
    q = (np.abs(num) << 7) // np.maximum(den, 1)
    return np.where(num < 0, -q, q)


def _vertex_q8(a, b, c):
    den = 2 * b - a - c
    off = _floordiv_signed_q7(c - a, den)
    return np.where(den <= 0, 0, np.clip(off, -128, 128))


def _phase_q16(x, y, atan_t):
    x = x.copy()
    y = y.copy()
    big = 0x3FFFFFF
    while True:
        over = (x > big) | (x < -big) | (y > big) | (y < -big)
        if not over.any():
            break
        x = np.where(over, x >> 1, x)
        y = np.where(over, y >> 1, y)
    neg = x < 0
    x = np.where(neg, -x, x)
    y = np.where(neg, -y, y)
    a = np.where(neg, 32768, 0)
    for i in range(16):
        dx = y >> i
        dy = x >> i
        up = y > 0
        x = np.where(up, x + dx, x - dx)
        y = np.where(up, y - dy, y + dy)
        a = np.where(up, a + atan_t[i], a - atan_t[i])
    return a & 0xFFFF


def _edge_q8(mag2, p, lo, level, band=256):
    """usloc.dsp._edge_q8 per row: the last window at or before p, not before lo, whose squared
    magnitude is under level^2, interpolated to the crossing; -1 where there is none. Searched
    in the `band` windows before the peak first (where a burst's edge is), then, for the rows
    whose crossing lies further back, over the whole frame."""
    m, nwin = mag2.shape
    rows = np.arange(m)
    l2 = (level * level)[:, None]
    start = np.maximum(p - band, 0)
    k = start[:, None] + np.arange(band + 1)
    kc = np.minimum(k, nwin - 1)
    under = (mag2[rows[:, None], kc] < l2) & (k <= p[:, None]) & (k >= lo[:, None])
    found = under.any(axis=1)
    i = np.where(found, start + band - np.argmax(under[:, ::-1], axis=1), -1)
    far = np.flatnonzero(~found & (start > lo))
    if len(far):
        kk = np.arange(nwin)
        u = (mag2[far] < l2[far]) & (kk <= p[far, None]) & (kk >= lo[far, None])
        i[far] = np.where(u.any(axis=1), nwin - 1 - np.argmax(u[:, ::-1], axis=1), -1)
    ic = np.clip(i, 0, nwin - 2)
    a = _isqrt(mag2[rows, ic])
    b = _isqrt(mag2[rows, ic + 1])
    frac = np.where(b > a, ((level - a) << 8) // np.maximum(b - a, 1), 0)
    return np.where(i < 0, -1, (ic << 8) + frac)


def _ratio_q8(num, den):
    den = np.maximum(den, 1)
    q = num // den
    r = num - q * den
    while True:
        big = den >= 0x400000
        if not big.any():
            break
        den = np.where(big, den >> 1, den)
        r = np.where(big, r >> 1, r)
    den = np.maximum(den, 1)
    return np.where(q >= (_CLIP_Q8 >> 8), _CLIP_Q8, (q << 8) + (r << 8) // den)


class Spectrum:
    """The sliding bin of every window start of a batch of frames (M, n) uint8, computed once;
    detect() then runs any of the Detector's settings on it."""

    def __init__(self, frames, window=_CAP["window"], bin=_CAP["bin"]):
        x = np.asarray(frames, dtype=np.int32)  # x * twiddle < 2^23: exact in int32
        m, n = x.shape
        self.n, self.window, self.bin = n, window, bin
        parts = []
        for tw in _tiled_twiddles(window, bin, n):
            # the running sums wrap around int32, but each window's difference is the exact sum
            # modulo 2^32, and that sum is below 2^31 (as on the board): 3x less memory traffic
            cum = np.zeros((m, n + 1), dtype=np.int32)
            np.cumsum(x * tw, axis=1, dtype=np.int32, out=cum[:, 1:])
            # absolute phase, as usloc.dsp
            parts.append((cum[:, window:] - cum[:, :-window]).astype(np.int64))
        self.re, self.im = parts
        bound = (window * (x.max(axis=1) - x.min(axis=1)).astype(np.int64) * (dsp.W + 2)) >> 1
        shift = np.zeros(m, dtype=np.int64)
        while True:
            more = (bound >> shift) > _MAG2_LIMIT
            if not more.any():
                break
            shift += more
        self.shift = shift
        a = self.re >> shift[:, None]
        b = self.im >> shift[:, None]
        self.mag2 = a * a + b * b
        self._cum = np.zeros((m, self.mag2.shape[1] + 1), dtype=np.int64)
        np.cumsum(self.mag2, axis=1, out=self._cum[:, 1:])

    def magnitudes(self):
        """(M, windows) magnitudes in ADC LSB units, as Detector.magnitudes()."""
        return np.sqrt(self.mag2) * (2.0 ** self.shift[:, None]) / dsp.W

    def _mean(self, rows, lo, hi):
        cnt = hi - lo
        s = self._cum[rows, np.clip(hi, 0, None)] - self._cum[rows, np.clip(lo, 0, None)]
        return np.where(cnt > 0, s // np.maximum(cnt, 1), 0)

    def detect(self, step=_CAP["step"], refine=_CAP["refine"], min_snr_db=_CAP["min_snr_db"],
               phase_offset=_CAP["phase_offset"], lo=0, hi=-1,
               edge_fraction=_CAP["edge_fraction"], phase_min_snr_db=_CAP["phase_min_snr_db"]):
        """Arrivals for every row; lo, hi: ints or per-row arrays (inclusive window starts).
        The defaults are the site's capture defaults (usloc.site.CAPTURE_DEFAULTS)."""
        if refine not in dsp.REFINE:
            raise ValueError("refine: one of " + ", ".join(dsp.REFINE))
        if step < 1 or (step > 1 and refine != "none"):  # as usloc.dsp.Detector
            raise ValueError("refine needs step 1 "
                             "(the paper's step-N/2 evaluation is refine='none')")
        mag2 = self.mag2
        m, nwin = mag2.shape
        last = nwin - 1
        nw = self.window
        rows = np.arange(m)
        hi = np.broadcast_to(np.asarray(hi, dtype=np.int64), (m,))
        hi = np.where((hi < 0) | (hi > last), last, hi)
        lo = np.maximum(np.broadcast_to(np.asarray(lo, dtype=np.int64), (m,)), 0)
        lo = np.minimum(lo, hi)
        k = np.arange(nwin)
        if step == 1 and not lo.any() and (hi == last).all():
            p = np.argmax(mag2, axis=1)  # the whole frame: no mask to build
        else:
            allowed = (k >= lo[:, None]) & (k <= hi[:, None])
            if step > 1:
                allowed &= (k - lo[:, None]) % step == 0
            p = np.argmax(np.where(allowed, mag2, -1), axis=1)
        peak2 = mag2[rows, p]
        before = p - nw >= nw
        floor2 = np.where(before, self._mean(rows, np.zeros(m, dtype=np.int64), p - nw),
                          self._mean(rows, np.minimum(p + 3 * nw, last), np.full(m, last + 1)))
        snr2_q8 = _ratio_q8(peak2, floor2)
        q8 = p << 8
        mode = dsp.REFINE.index(refine)
        no_edge = np.zeros(m, dtype=bool)
        inner = (lo < p) & (p < hi) if mode != dsp.REFINE_NONE else np.zeros(m, dtype=bool)
        if mode in (dsp.REFINE_PARABOLA, dsp.REFINE_PHASE):
            pm = np.clip(p - 1, 0, last)
            pp = np.clip(p + 1, 0, last)
            vertex = _vertex_q8(_isqrt(mag2[rows, pm]), _isqrt(peak2), _isqrt(mag2[rows, pp]))
            q8 = np.where(inner, q8 + vertex, q8)
        elif mode in (dsp.REFINE_EDGE, dsp.REFINE_EDGE_PHASE):
            edge_q8 = int(edge_fraction * 256 + 0.5)
            level = (_isqrt(peak2) * edge_q8) >> 8
            c = _edge_q8(mag2, p, lo, level)
            found = c >= 0
            no_edge = inner & ~found
            q8 = np.where(inner & found, c + nw * (256 - edge_q8), q8)
        coarse_q8 = q8
        fine_q8 = np.full(m, -1, dtype=np.int64)
        if mode in (dsp.REFINE_PHASE, dsp.REFINE_EDGE_PHASE):
            off_q8 = int(math.floor(phase_offset * 256 + 0.5))
            min_ph = min(int(256 * 10 ** (phase_min_snr_db / 10) + 0.5), _CLIP_Q8)
            atan_t = [int(math.atan(2.0 ** -i) / (2 * math.pi) * 65536 + 0.5) for i in range(16)]
            per = (nw << 8) // self.bin
            ph = _phase_q16(self.re[rows, p], self.im[rows, p], atan_t)
            fine = (((ph - 16384) & 0xFFFF) * per) >> 16
            kk = (q8 + off_q8 - fine + (per >> 1)) // per
            use = (snr2_q8 >= min_ph) & ~no_edge
            q8 = np.where(inner, np.where(use, fine + kk * per, q8 + off_q8), q8)
            fine_q8 = np.where(inner & use, fine, -1)
        min_q8 = int(256 * 10 ** (min_snr_db / 10) + 0.5)
        code = np.where(snr2_q8 < min_q8, dsp.ARRIVAL_LOW_SNR,
                        np.where((p == lo) | (p + step > hi) | no_edge, dsp.ARRIVAL_EDGE,
                                 dsp.ARRIVAL_OK))
        return Arrivals(window=nw, bin=self.bin, peak=p, index_q8=q8, coarse_q8=coarse_q8,
                        fine_q8=fine_q8, peak2=peak2, floor2=floor2, snr2_q8=snr2_q8,
                        shift=self.shift, code=code)
