"""40 kHz arrival detection: the magnitude of one DFT bin over a sliding window, at every window
position of a frame, by an exact integer sliding DFT.

Why it is exact: with the phase referred to the absolute sample index m, the bin of the window
starting at i is Y_i = sum_{m=i}^{i+N-1} x[m] w[m mod N], w[m] = W e^(-j 2 pi K m / N) quantised
to integers. Every window covers each residue m mod N exactly once, so
Y_{i+1} = Y_i + (x[i+N] - x[i]) w[i mod N] is the same integer as the window's own sum: nothing
drifts, and |Y_i| is the magnitude of the ordinary DFT of x[i:i+N] (the phase factor differs).
The twiddle tables are made zero-sum, so DC (any constant offset of the frame) cancels exactly:
nothing assumes mid-scale 128.

Integers stay inside 32 bits for the board (tests/test_dsp_int32.py): |Y| <= N * 255/2 * (W+2)
< 2^31 with W = 2^14, and the squared magnitude is stored after an adaptive right shift chosen
from the frame's peak-to-peak so that it is < 2^30 (a MicroPython small int: no allocation).

The hot loops are @micropython.viper on the board and the same source as plain Python on CPython;
both give identical integers (tests/test_parity.py). Detector.detect allocates nothing."""
import math

from ._mp import micropython, const, ptr8, ptr16, ptr32

W = const(16384)  # twiddle scale: quantisation error <= 1/W of a sample's weight
_BIAS = const(32768)  # tables are stored biased in array('H'): viper loads 16 bits unsigned
_MAG2_LIMIT = const(32000)  # (Y >> shift) <= this keeps the squared magnitude < 2^30
_CLIP_Q8 = const(1 << 29)  # SNR power ratio clip, x256 (~63 dB)

# Arrival.code: an index into REASONS
ARRIVAL_OK = const(0)
ARRIVAL_LOW_SNR = const(1)       # peak not min_snr_db above the noise floor
ARRIVAL_EDGE = const(2)          # peak on the searched range's border, or no rising edge: cut off
ARRIVAL_SHORT_FRAME = const(3)   # the frame is shorter than n samples
REASONS = ("ok", "low_snr", "edge", "short_frame")
# Limits of the 32-bit board arithmetic: |Y| bound N * 255/2 * (W + 2) < 2^30 needs N <= 256
# (and the 31-bit small ints detect returns); sum and mean of a frame and of its mag2 stay in
# 32 bits up to 16384 samples; the SNR clips at _CLIP_Q8 (63.2 dB).
MAX_WINDOW = const(256)
MAX_SAMPLES = const(16384)
MAX_SNR_DB = const(60)
MAX_PHASE_OFFSET = const(1000)  # samples: |phase_offset| (usloc calibrate's are ~1)
# Detector.refine: an index into REFINE
REFINE_NONE = const(0)
REFINE_PARABOLA = const(1)
REFINE_PHASE = const(2)
REFINE_EDGE = const(3)
REFINE_EDGE_PHASE = const(4)
REFINE = ("none", "parabola", "phase", "edge", "edge_phase")
# The defaults of Detector and arrival(), the paper's capture: 2700 samples 4 us apart (10.8 ms),
# a 125-sample window (500 us, 20 periods of 40 kHz: bin 20). usloc.site.CAPTURE_DEFAULTS is
# made of these.
DEFAULT_N_SAMPLES = const(2700)
DEFAULT_WINDOW = const(125)
DEFAULT_BIN = const(20)
DEFAULT_STEP = const(1)
DEFAULT_REFINE = "edge"
DEFAULT_MIN_SNR_DB = 12.0
DEFAULT_PHASE_OFFSET = 0.0
DEFAULT_EDGE_FRACTION = 0.75
DEFAULT_PHASE_MIN_SNR_DB = 30.0


def twiddles(window=DEFAULT_WINDOW, bin=DEFAULT_BIN, scale=W):
    """(cos, sin) integer tables of length `window`: round(scale * cos/sin(2 pi bin m / window)),
    nudged so that each table sums to exactly 0 (DC rejected exactly); each entry stays within
    1 of the exact value. The same integers on the board's float32 as on a desktop's doubles:
    each value is computed once per residue k = bin m mod window, from an exact angle
    2 pi k / window with k <= window / 2 and mirrored (so equal entries are equal bit for bit
    and the nudge's ties break alike), and no entry sits within float32 error of a rounding
    boundary (tests/test_dsp.py checks the margins)."""
    out = []
    for f, mirror in ((math.cos, 1), (math.sin, -1)):
        by_k = [0.0] * window
        for k in range(window // 2 + 1):
            v = scale * f(2 * math.pi * k / window)
            by_k[k] = v
            by_k[(window - k) % window] = mirror * v if k else v
        exact = [by_k[(bin * m) % window] for m in range(window)]
        q = [int(math.floor(e + 0.5)) for e in exact]
        excess = sum(q)
        while excess:
            s = 1 if excess > 0 else -1
            # move the entry rounded furthest in the excess's direction one step back
            best = 0
            for m in range(window):
                if (q[m] - exact[m]) * s > (q[best] - exact[best]) * s:
                    best = m
            q[best] -= s
            excess -= s
        out.append(q)
    return out[0], out[1]


@micropython.viper
def _stats(frame: ptr8, n: int, out: ptr32):
    # out[0] = sum, out[1] = min, out[2] = max of the frame's first n samples
    lo = 255
    hi = 0
    s = 0
    for i in range(n):
        v = int(frame[i])
        s += v
        if v < lo:
            lo = v
        if v > hi:
            hi = v
    out[0] = s
    out[1] = lo
    out[2] = hi


@micropython.viper
def _sliding(frame: ptr8, n: int, nw: int, ct: ptr16, st: ptr16, shift: int, mag2: ptr32):
    # mag2[i] = (re_i >> shift)^2 + (im_i >> shift)^2 for window starts i = 0 .. n - nw
    re = 0
    im = 0
    for m in range(nw):
        v = int(frame[m])
        re += v * (int(ct[m]) - _BIAS)
        im += v * (int(st[m]) - _BIAS)
    a = re >> shift
    b = im >> shift
    mag2[0] = a * a + b * b
    j = 0
    for i in range(n - nw):
        d = int(frame[i + nw]) - int(frame[i])
        re += d * (int(ct[j]) - _BIAS)
        im += d * (int(st[j]) - _BIAS)
        j += 1
        if j == nw:
            j = 0
        a = re >> shift
        b = im >> shift
        mag2[i + 1] = a * a + b * b


try:  # the firmware's C kernels (firmware/dspc), the same integers: tests/test_m4_board.py
    import _uslocdsp

    _stats = _uslocdsp.stats
    _sliding = _uslocdsp.sliding
except ImportError:
    pass


@micropython.viper
def _argmax(mag2: ptr32, lo: int, hi: int, step: int) -> int:
    best = lo
    top = int(mag2[lo])
    i = lo + step
    while i <= hi:
        v = int(mag2[i])
        if v > top:
            top = v
            best = i
        i += step
    return best


@micropython.viper
def _mean(mag2: ptr32, lo: int, hi: int) -> int:
    # mean of mag2[lo:hi] (values < 2^30) in 32-bit words: sum split in 16-bit halves
    cnt = hi - lo
    if cnt <= 0:
        return 0
    sl = 0
    sh = 0
    for i in range(lo, hi):
        v = int(mag2[i])
        sl += v & 0xFFFF
        sh += v >> 16
    qh = sh // cnt
    r = sh - qh * cnt
    return (qh << 16) + ((r << 16) + sl) // cnt


@micropython.viper
def _ratio_q8(num: int, den: int) -> int:
    # 256 * num / den for 0 <= num, den < 2^30, clipped to _CLIP_Q8, without 32-bit overflow
    if den < 1:
        den = 1
    q = num // den
    if q >= (_CLIP_Q8 >> 8):
        return _CLIP_Q8
    r = num - q * den
    while den >= 0x400000:
        den >>= 1
        r >>= 1
    if den < 1:
        den = 1
    return (q << 8) + (r << 8) // den


@micropython.viper
def isqrt(v: int) -> int:
    # floor(sqrt(v)) by Newton's iteration, 0 for v <= 0 (here the magnitudes; usloc.track's
    # coarse spread)
    if v <= 0:
        return 0
    x = v
    y = (x + 1) >> 1
    while y < x:
        x = y
        y = (x + v // x) >> 1
    return x


@micropython.viper
def _edge_q8(mag2: ptr32, p: int, lo: int, level: int) -> int:
    # where the magnitude last rises through `level` before the peak p, samples x 256, linear
    # between the two windows around it; -1 when it does not within lo..p
    l2 = level * level
    i = p
    while i > lo and int(mag2[i]) >= l2:
        i -= 1
    if int(mag2[i]) >= l2:
        return -1
    a = int(isqrt(mag2[i]))
    b = int(isqrt(mag2[i + 1]))
    if b <= a:
        return i << 8
    return (i << 8) + (((level - a) << 8) // (b - a))


@micropython.viper
def _window(frame: ptr8, p: int, nw: int, ct: ptr16, st: ptr16, out: ptr32):
    # out[0], out[1] = re, im of the window starting at p (absolute phase, as in _sliding)
    re = 0
    im = 0
    j = p % nw
    for m in range(p, p + nw):
        v = int(frame[m])
        re += v * (int(ct[j]) - _BIAS)
        im += v * (int(st[j]) - _BIAS)
        j += 1
        if j == nw:
            j = 0
    out[0] = re
    out[1] = im


@micropython.viper
def _phase_q16(x: int, y: int, atan_t: ptr16) -> int:
    # atan2(y, x) in 1/65536 turns, 0..65535, by CORDIC vectoring (16 rotations)
    while x > 0x3FFFFFF or x < -0x3FFFFFF or y > 0x3FFFFFF or y < -0x3FFFFFF:
        x >>= 1
        y >>= 1
    a = 0
    if x < 0:  # rotate by half a turn into the right half-plane
        x = 0 - x
        y = 0 - y
        a = 32768
    for i in range(16):
        t = int(atan_t[i])
        dx = y >> i
        dy = x >> i
        if y > 0:
            x += dx
            y -= dy
            a += t
        else:
            x -= dx
            y += dy
            a -= t
    return a & 0xFFFF


@micropython.viper
def _vertex_q8(a: int, b: int, c: int) -> int:
    # sub-sample offset x256 of a parabola's vertex through (-1, a), (0, b), (1, c), b the largest
    den = 2 * b - a - c
    if den <= 0:
        return 0
    num = c - a
    if num < 0:
        off = 0 - (((0 - num) << 7) // den)
    else:
        off = (num << 7) // den
    if off > 128:
        return 128
    if off < -128:
        return -128
    return off


def pick_q8(fine_q8, target_q8, period_q8):
    """The arrival fine + k * period nearest target (samples x 256)."""
    return fine_q8 + ((target_q8 - fine_q8 + (period_q8 >> 1)) // period_q8) * period_q8


class Arrival:
    """One frame's arrival. Integer fields are what the board computes without allocating;
    the float properties convert them to the units of docs/api.md when read."""

    def __init__(self):
        self.peak = 0  # window start with the largest magnitude (samples)
        self.index_q8 = 0  # refined window start, samples x 256
        self.peak2 = 0  # squared magnitude at the peak, in units of (2^shift / W)^2
        self.floor2 = 0  # mean squared magnitude of the noise region, same units
        self.snr2_q8 = 0  # peak2 / floor2, x 256, clipped at 2^29
        self.shift = 0
        self.dc_q8 = 0  # frame mean x 256 (diagnostic: DC itself is rejected exactly)
        self.coarse_q8 = 0  # the estimate the phase refinement starts from, samples x 256
        self.fine_q8 = -1  # the phase's onset modulo one period, samples x 256 (-1: not used)
        self.code = ARRIVAL_SHORT_FRAME  # index into REASONS

    @property
    def ok(self):
        return self.code == ARRIVAL_OK

    @property
    def reason(self):
        return REASONS[self.code]

    @property
    def index(self):
        return self.index_q8 / 256

    @property
    def magnitude(self):
        return math.sqrt(self.peak2) * (1 << self.shift) / W

    @property
    def noise(self):
        return math.sqrt(self.floor2) * (1 << self.shift) / W

    @property
    def snr(self):
        return math.sqrt(self.snr2_q8 / 256)

    @property
    def snr_db(self):
        return 10 * math.log10(max(self.snr2_q8, 1) / 256)

    @property
    def dc(self):
        return self.dc_q8 / 256

    def __repr__(self):
        return "Arrival(index=%.3f, magnitude=%.1f, snr_db=%.1f, %s)" % (
            self.index, self.magnitude, self.snr_db, self.reason)


class Detector:
    """Arrival detector with its buffers made once: detect() allocates nothing.

    n: frame length (samples); window, bin: the DFT (125 and 20: 500 us, 20 periods of 40 kHz at
    250 kS/s); step: evaluate every step-th window start (1: all; the paper used N/2 = 62);
    refine (step 1 only):
      "none"     the integer window start of the largest magnitude (the paper's argmax);
      "parabola" the vertex of a parabola through the magnitudes around the peak;
      "phase"    the bin's phase at the peak gives the onset modulo one 40 kHz period
                 (window/bin samples), the parabola picks the period: far finer, but it needs
                 phase_offset (samples), the shape constant "phase onset - coarse estimate" of
                 the system's transducers, within a quarter period (usloc calibrate fits it; 0
                 for an ideal rectangular burst). The result is then the phase-derived onset;
      "edge"     constant-fraction timing: where the magnitude rises through edge_fraction of
                 its peak, plus window * (1 - edge_fraction) (the onset of an ideal burst). The
                 leading edge is steep where the top of a transducer's burst is flat, and no
                 later echo reaches it: several times less noisy than the vertex;
      "edge_phase" the phase, with the edge picking the period (fewer period slips).
    phase_min_snr_db: the phase modes use the phase only from this SNR up, where the coarse
    estimate is steady enough to pick the right period; below it, coarse + phase_offset.
    min_snr_db: below it the arrival is "low_snr"."""

    def __init__(self, n=DEFAULT_N_SAMPLES, window=DEFAULT_WINDOW, bin=DEFAULT_BIN,
                 step=DEFAULT_STEP, refine=DEFAULT_REFINE, min_snr_db=DEFAULT_MIN_SNR_DB,
                 phase_offset=DEFAULT_PHASE_OFFSET, edge_fraction=DEFAULT_EDGE_FRACTION,
                 phase_min_snr_db=DEFAULT_PHASE_MIN_SNR_DB):
        import array

        if not 0 < 2 * bin < window <= MAX_WINDOW or not window < n <= MAX_SAMPLES or step < 1:
            raise ValueError("need 0 < 2*bin < window <= %d, window < n <= %d, step >= 1"
                             % (MAX_WINDOW, MAX_SAMPLES))
        if refine not in REFINE:
            raise ValueError("refine: one of " + ", ".join(REFINE))
        if step > 1 and refine != "none":
            raise ValueError("refine needs step 1 (the paper's step-N/2 evaluation is "
                             "refine='none')")
        if not 0 <= min_snr_db <= MAX_SNR_DB:
            raise ValueError("min_snr_db: 0 .. %d (the SNR is clipped at 63 dB)" % MAX_SNR_DB)
        if not 0 <= phase_min_snr_db <= 1000:  # from the clip (63 dB) on: the phase never
            raise ValueError("phase_min_snr_db: 0 .. 1000 dB")
        if not -MAX_PHASE_OFFSET <= phase_offset <= MAX_PHASE_OFFSET:
            raise ValueError("phase_offset: -%d .. %d samples" % (MAX_PHASE_OFFSET,
                                                                 MAX_PHASE_OFFSET))
        self.n = n
        self.window = window
        self.step = step
        self.refine = REFINE.index(refine)
        self.min_snr_q8 = int(256 * 10 ** (min_snr_db / 10) + 0.5)
        self.phase_min_snr_q8 = min(int(256 * 10 ** (min(phase_min_snr_db, 70) / 10) + 0.5),
                                   _CLIP_Q8)
        self.period_q8 = (window << 8) // bin  # one 40 kHz period in samples x 256 (1600)
        self.phase_offset_q8 = int(math.floor(phase_offset * 256 + 0.5))
        if not 0.05 <= edge_fraction <= 0.95:
            raise ValueError("edge_fraction: 0.05 .. 0.95")
        self.edge_q8 = int(edge_fraction * 256 + 0.5)
        c, s = twiddles(window, bin)
        self.cos_t = array.array("H", [v + _BIAS for v in c])
        self.sin_t = array.array("H", [v + _BIAS for v in s])
        self.atan_t = array.array("H", [int(math.atan(2.0 ** -i) / (2 * math.pi) * 65536 + 0.5)
                                        for i in range(16)])
        self.mag2 = array.array("i", bytes(4 * (n - window + 1)))
        self._buf = array.array("i", [0, 0, 0])
        self.result = Arrival()

    def detect(self, frame, lo=0, hi=-1, tracked=False):
        """Fill and return self.result for one frame; lo/hi gate the window starts searched
        (inclusive; hi < 0 means the last one). tracked (phase modes): the frame of a beacon
        whose period a usloc.track.Track picks, so the phase is measured at any SNR (fine_q8
        is set whenever the edge is found), not only from phase_min_snr_db up."""
        r = self.result
        n = self.n
        last = n - self.window
        if len(frame) < n:
            r.code = ARRIVAL_SHORT_FRAME
            return r
        self._magnitudes(frame)
        if hi < 0 or hi > last:
            hi = last
        if lo < 0:
            lo = 0
        if lo > hi:
            lo = hi
        p = self._peak(lo, hi)
        no_edge = self._refine_index(frame, p, lo, hi, tracked)
        if r.snr2_q8 < self.min_snr_q8:  # before "edge": a frame of noise is that first
            r.code = ARRIVAL_LOW_SNR
        elif p == lo or p + self.step > hi or no_edge:
            r.code = ARRIVAL_EDGE
        else:
            r.code = ARRIVAL_OK
        return r

    def _magnitudes(self, frame):
        # self.mag2 of every window start; result.dc_q8 and result.shift
        r = self.result
        n = self.n
        nw = self.window
        buf = self._buf
        _stats(frame, n, buf)
        r.dc_q8 = (buf[0] << 8) // n
        # |Y| <= N * ptp/2 * (W + 2): the smallest shift that keeps (|Y| >> shift) <= _MAG2_LIMIT
        bound = (nw * (buf[2] - buf[1]) * (W + 2)) >> 1
        shift = 0
        while (bound >> shift) > _MAG2_LIMIT:
            shift += 1
        r.shift = shift
        _sliding(frame, n, nw, self.cos_t, self.sin_t, shift, self.mag2)

    def _peak(self, lo, hi):
        # the window start p of the largest magnitude in lo..hi; result.peak, peak2, floor2 and
        # snr2_q8 (= peak2 / floor2)
        r = self.result
        mag2 = self.mag2
        nw = self.window
        last = self.n - nw
        p = _argmax(mag2, lo, hi, self.step)
        r.peak = p
        r.peak2 = mag2[p]
        # noise floor: the windows wholly before the arrival; when the arrival is too early for
        # that, the windows after its ring-down (3 windows on)
        if p - nw >= nw:
            r.floor2 = _mean(mag2, 0, p - nw)
        else:
            r.floor2 = _mean(mag2, min(p + 3 * nw, last), last + 1)
        r.snr2_q8 = _ratio_q8(r.peak2, r.floor2)
        return p

    def _refine_index(self, frame, p, lo, hi, tracked):
        # result.coarse_q8, fine_q8 and index_q8 of the peak p by self.refine; True when an edge
        # mode finds no rising edge within lo..p
        r = self.result
        mag2 = self.mag2
        nw = self.window
        q8 = p << 8
        mode = self.refine
        inner = mode != REFINE_NONE and lo < p < hi
        no_edge = False
        if inner and (mode == REFINE_PARABOLA or mode == REFINE_PHASE):
            q8 += _vertex_q8(isqrt(mag2[p - 1]), isqrt(mag2[p]), isqrt(mag2[p + 1]))
        elif inner:
            c = _edge_q8(mag2, p, lo, (isqrt(r.peak2) * self.edge_q8) >> 8)
            no_edge = c < 0
            if not no_edge:
                q8 = c + nw * (256 - self.edge_q8)
        r.coarse_q8 = q8
        r.fine_q8 = -1
        if inner and (mode == REFINE_PHASE or mode == REFINE_EDGE_PHASE):
            # phase only from phase_min_snr up (or tracked); otherwise the coarse estimate
            # shifted by the same shape constant, so both estimate one quantity
            if not no_edge and (tracked or r.snr2_q8 >= self.phase_min_snr_q8):
                q8 = self._phase_onset_q8(frame, p, q8 + self.phase_offset_q8)
            else:
                q8 += self.phase_offset_q8
        r.index_q8 = q8
        return no_edge

    def _phase_onset_q8(self, frame, p, target_q8):
        # A burst sin(w (k - s)) gives the bin phase pi/2 + w s: s modulo one period P. Take the
        # s = fine + k P nearest to the target (coarse + shape offset).
        buf = self._buf
        _window(frame, p, self.window, self.cos_t, self.sin_t, buf)
        per = self.period_q8
        fine = (((_phase_q16(buf[0], buf[1], self.atan_t) - 16384) & 0xFFFF) * per) >> 16
        self.result.fine_q8 = fine
        return pick_q8(fine, target_q8, per)

    def magnitudes(self):
        """The last frame's magnitude at every window start (floats, ADC LSB units)."""
        k = (1 << self.result.shift) / W
        return [math.sqrt(v) * k for v in self.mag2]


_detectors = {}


def arrival(frame, n=None, window=DEFAULT_WINDOW, bin=DEFAULT_BIN, step=DEFAULT_STEP,
            refine=DEFAULT_REFINE, min_snr_db=DEFAULT_MIN_SNR_DB,
            phase_offset=DEFAULT_PHASE_OFFSET, edge_fraction=DEFAULT_EDGE_FRACTION,
            phase_min_snr_db=DEFAULT_PHASE_MIN_SNR_DB, lo=0, hi=-1):
    """The arrival in one frame, as a new Arrival (a Detector per parameter set is kept)."""
    key = (len(frame) if n is None else n, window, bin, step, refine, min_snr_db, phase_offset,
           edge_fraction, phase_min_snr_db)
    det = _detectors.get(key)
    if det is None:
        det = _detectors[key] = Detector(*key)
    res = det.detect(frame, lo, hi)
    out = Arrival()
    for k in ("peak", "index_q8", "coarse_q8", "fine_q8", "peak2", "floor2", "snr2_q8", "shift",
              "dc_q8", "code"):
        setattr(out, k, getattr(res, k))
    return out
