"""Carrier-phase tracking of one beacon's range across triggers (a Hatch filter).

The phase of the 40 kHz bin gives an arrival modulo one period P (6.25 samples, 8.6 mm at 20 C);
the coarse estimate (the magnitude's edge) says which period, with a noise of samples. Between
triggers the range moves far less than P/2 once the motion is predicted, so the phase arrivals
form one continuous carrier track, and coarse - carrier is the same whole number of periods on
every trigger, plus the coarse estimate's noise. Its running mean (1/n up to `settle` arrivals,
then 1/settle) picks the period, 1/sqrt(n) steadier than one frame; its standard error says
when that period is sure (`settled`).

Acquiring (the first `acquire` arrivals): the phases unwrapped along the coarse estimates'
slope, or on the periods of an outside prediction sure to P/3 (sd; a beacon taken up again by a
running filter). Locked: each phase takes the period nearest an alpha-beta prediction, pulled
towards the frame's coarse estimate by their variances; a coarse estimate (near) a whole period
off twice in a row is a carrier slip and moves the track at once; lost_after arrivals in a row
that fail or disagree by more than 2 P reset it. Why the gains and thresholds are what they are:
docs/twin.md, "Why the tracker and the detector are tuned as they are".

Integers throughout (samples x 256): board-safe and allocation-free.

    trk = Track(det.period_q8, det.phase_offset_q8)   # det: a usloc.dsp.Detector, phase mode
    r = det.detect(frame, tracked=True)               # the phase at any SNR
    index_q8 = trk.step(r.ok, r.fine_q8, r.coarse_q8)  # -1: no arrival"""
from .dsp import ARRIVAL_OK, REFINE_EDGE_PHASE, REFINE_PHASE, isqrt, pick_q8


def _slope(a, n):
    """Least-squares slope of a[0..n-1] against their index, x1 (a's units per step)."""
    num = 0
    den = 0
    for t in range(n):
        u = 2 * t - (n - 1)  # twice the time from the middle
        num += u * a[t]
        den += u * u
    return (2 * num) // den if den else 0


class Track:
    def __init__(self, period_q8, offset_q8, acquire=5, settle=32, lost_after=3):
        self.period_q8 = period_q8
        self.offset_q8 = offset_q8
        self.acquire = acquire
        self.settle = settle
        self.lost_after = lost_after
        self._acq = [0] * acquire  # acquiring: each arrival's coarse + offset,
        self._car = [0] * acquire  # and its phase onset, then its place on the carrier track
        self._place_q16 = (period_q8 // self.PLACE_PER_SD) ** 2  # _gather
        self.reset()

    def reset(self):
        self.locked = False
        self.count = 0  # acquiring: arrivals gathered; locked: the weight of amb_q8's mean
        self.pos_q8 = 0  # smoothed arrival and its change per trigger (the alpha-beta filter
        self.vel_q8 = 0  # that predicts the next arrival: see step)
        self.amb_q8 = 0  # mean of coarse + offset - carrier: the period's error, |.| <= per/2
        self.var_q8 = 0  # and the variance of its terms (samples x 256, squared)
        self.ivar_q8 = 0  # variance of the alpha-beta prediction's error (its innovations)
        self.bad = 0  # consecutive failed or disagreeing arrivals
        self.settled = False  # the last arrival step() returned is on a sure period: _judge()
        self._slip = 0  # the period count of a held-out arrival (see step), 0: none
        self.margin_q8 = 0  # the last locked pick's distance to the period boundary (_pick)
        self.chk_q8 = 0  # short mean of the coarse residual e (step)
        self.moved = 0  # the last arrival moved by moved periods (chk beyond P/2), 0: not
        self._placed = 0  # acquiring: arrivals placed by an outside prediction (_gather)

    def _acquire(self):
        # The arrivals so far as one carrier track: each phase onset on the period nearest the
        # previous one plus s, the coarse estimates' least-squares slope (s = 0 unless
        # s^2 > 9 var(s): a slope within 3 sigma of 0 is noise, and a standing tag's track must
        # not drift with it). Then the whole periods nearest the mean amb of coarse - carrier,
        # leaving amb in [-P/2, P/2]: the 1/n mean the locked track goes on with. Returns the
        # last arrival on that period.
        n = self.count
        a = self._acq
        car = self._car
        per = self.period_q8
        placed = self._placed == n  # every arrival on a sure outside prediction's period
        s = _slope(a, n)
        own = False
        if placed:
            s = 0  # the prediction set every period: nothing to unwrap along a slope
        elif n > 2:
            mean = 0
            for t in range(n):
                mean += a[t]
            mean //= n
            ss = 0
            for t in range(n):
                r = a[t] - mean - (s * (2 * t - (n - 1))) // 2
                ss += r * r
            den = (n - 1) * n * (n + 1) // 3  # sum of (2t - (n - 1))^2
            # var(slope) = ss / (n - 2) * 4 / den; the division first keeps small ints
            if s * s <= 36 * (ss // ((n - 2) * den)):
                s = 0
        elif n < 2 or abs(pick_q8(car[1], car[0], per) - car[0]) <= per >> 2:
            # 2 arrivals, no slope to test: the coarse step is kept only if the second phase
            # onset moved over P/4 from the first (mod P); a standing tag's does not
            s = 0
        else:
            own = True
        k = car[0]
        tot = a[0] - k
        for t in range(1, n):
            k = car[t] if placed else pick_q8(car[t], k + s, per)
            car[t] = k
            tot += a[t] - k
        amb = tot // n
        ss = 0
        for t in range(n):
            r = a[t] - car[t] - amb
            ss += r * r
        self.var_q8 = ss // (n - 1) if n > 1 else 0
        # placed: the prediction's periods stand; a mean amb beyond P/2 (the coarse estimates'
        # say otherwise) moves the track at its first locked arrival, as any locked track's
        move = 0 if placed else ((amb + (per >> 1)) // per) * per
        self.amb_q8 = amb - move
        # moving, 2 arrivals: this one on the period nearest its own coarse estimate
        return pick_q8(k, a[1], per) if own else k + move

    def step(self, ok, fine_q8, coarse_q8, pred_q8=-1, pred_var_q16=0):
        """One trigger's arrival, as Detector.detect(frame, tracked=True) gives it: its ok flag,
        the phase onset modulo one period (fine_q8) and the coarse estimate. Returns the arrival
        (samples x 256) with the period this track picks, or -1 for a failed one. pred_q8 >= 0:
        the arrival predicted from outside (usloc.fuse: all beacons and the motion) with its
        variance pred_var_q16 ((samples x 256)^2); a locked track then weighs that prediction,
        not its own, against the frame's coarse estimate."""
        per = self.period_q8
        c = coarse_q8 + self.offset_q8  # the coarse estimate of the phase onset
        self.margin_q8 = per >> 1  # no weighed pick (acquiring, failed): as sure as can be
        self.moved = 0
        if not ok:
            self._miss()
            self.pos_q8 += self.vel_q8  # coast through the missing trigger
            return -1
        if not self.locked:
            return self._gather(fine_q8, c, pred_q8, pred_var_q16)
        pred = self.pos_q8 + self.vel_q8  # prediction x- = x + v
        idx = self._pick(fine_q8, c, pred, pred_q8, pred_var_q16)
        e = c - idx - self.amb_q8  # residual of coarse - carrier against its mean amb
        if abs(e) > 2 * per:
            # |e| > 2 P: an outlier, a jump or a lost track, a miss towards lost_after. The
            # track's pick stands while settled; an unsettled track gives way to the frame's
            # own pick (c - amb) when e is beyond 4 sigma (e^2 > 16 var)
            self._miss()
            self.pos_q8 = pred
            own = not self.settled and e * e > 16 * self.var_q8
            self.settled = False
            return pick_q8(fine_q8, c - self.amb_q8, per) if own else idx
        self.bad = 0
        # chk: the short mean of e (weight 1/4: variance ~ var / 7), of every arrival
        h = self.chk_q8 + ((e - self.chk_q8) >> 2)
        self.chk_q8 = h
        # k = round(e / P) != 0 beyond 4 sigma and within P/4 of k P, once 2 count >= settle: a
        # carrier slip or one bad coarse estimate. The first is held out (x- kept, not settled);
        # a second in a row with the same k is a slip: this arrival moves by k P. A residual
        # nearer P/2 is no slip (moved, it would be as far off the other way): a spot where
        # the coarse estimate reads long (seen in the twin: +0.55 P for 0.3 s at a corner)
        k = (e + (per >> 1)) // per
        sure = 2 * self.count >= self.settle  # var measured on enough arrivals
        if k and e * e > 16 * self.var_q8 and 4 * abs(e - k * per) < per and sure:
            if k != self._slip:
                self._slip = k
                self.pos_q8 = pred
                self.settled = False
                return idx
            idx += k * per
            e -= k * per
            self.moved = k
            self.chk_q8 = 0
        elif sure and (h > per >> 1 or h < -(per >> 1)) and 7 * h * h > 20 * self.var_q8:
            # chk beyond P/2 and 4.5 of its sigma (its variance ~ var / 7): the picks have been
            # a period off for arrivals in a row (a slip the outside prediction followed): this
            # arrival and x- move by k P. P/2 is the bound for var under (P/3)^2; 6 sigma kept
            # the noisier tracks (0.3-0.4 P) off for 10-20 arrivals, amb drifting towards the
            # slip as chk climbed
            k = 1 if h > 0 else -1
            idx += k * per
            e -= k * per
            pred += k * per
            self.moved = k
            self.chk_q8 = 0
        self._slip = 0
        # innovation r = idx - x-, clipped to [-P/2, P/2] (the most a pick nearest x- gives),
        # so an arrival moved by k P does not enter the velocity
        r = min(max(idx - pred, -(per >> 1)), per >> 1)
        self.ivar_q8 += (r * r - self.ivar_q8) >> 4  # ivar: running mean of r^2, weight 1/16
        # alpha-beta update, alpha = beta = 1/2: x = x- + r / 2, v = v + r / 2
        self.pos_q8 = pred + (r >> 1)
        self.vel_q8 += r >> 1
        self._learn(e)
        # invariant |amb| <= P/2: a mean beyond it puts the track one period off; move the
        # track and this arrival by P
        if self.amb_q8 > per >> 1:
            idx += per
            self.pos_q8 += per
            self.amb_q8 -= per
        elif self.amb_q8 < -(per >> 1):
            idx -= per
            self.pos_q8 -= per
            self.amb_q8 += per
        self._judge()
        return idx

    def _learn(self, e):
        # Welford's running mean and variance of e, n = count (capped at settle: from then on
        # an exponential average): amb = amb + e / n, var = var + (e (e - e / n) - var) / n.
        # The variance only while chk is within P/4 or 3 of its sigma (var / 7) of 0: a slip
        # building up must not widen the variance that is to find it
        if self.count < self.settle:
            self.count += 1
        n = self.count
        self.amb_q8 += e // n
        h = self.chk_q8
        if 4 * abs(h) <= self.period_q8 or 7 * h * h <= 9 * self.var_q8:
            self.var_q8 += (e * (e - e // n) - self.var_q8) // n

    def _gather(self, fine_q8, c, pred_q8, pred_var_q16):
        # acquiring: one more arrival, the track so far (_acquire); locked after `acquire`. An
        # outside prediction whose sd is under P / PLACE_PER_SD places the arrival: a beacon
        # taken up again by a running filter (a handover between beacons) is predicted to a mm
        # or two, where one coarse estimate at the beam edge is 3-4 mm rms off. The period
        # nearest pred + w (c - pred), w = pv / (pv + (P/4)^2): the frame's coarse estimate
        # weighed at about the spread measured for arrivals being acquired, unless it is beyond
        # 4 sigma of both (astray: an echo, the beam edge's tail; why these bounds: docs/twin.md,
        # "Why the tracker and the detector are tuned as they are")
        per = self.period_q8
        self.bad = 0
        if 0 <= pred_q8 and pred_var_q16 < self._place_q16:
            t = pred_var_q16 + (per >> 2) * (per >> 2)
            d = c - pred_q8
            w = 0 if abs(d) > 4 * isqrt(t) else (pred_var_q16 << 8) // t
            point = pred_q8 + ((d * w) >> 8)
            fine_q8 = pick_q8(fine_q8, point, per)
            self.margin_q8 = (per >> 1) - abs(fine_q8 - point)  # as a locked pick's (_pick)
            if self._placed < self.count:  # the arrivals before, unwrapped on coarse
                self.count = self._placed = 0  # estimates alone, give way: start from this one
            self._placed += 1
        self._acq[self.count] = c
        self._car[self.count] = fine_q8
        self.count += 1
        idx = self._acquire()
        if self.count == self.acquire:
            self.locked = True
            self.pos_q8 = idx
            self.vel_q8 = _slope(self._car, self.count)  # from the phases: steady
            self.ivar_q8 = (per >> 3) * (per >> 3)  # the prediction's variance, to be learnt
        self._judge()
        return idx

    def _pick(self, fine_q8, c, pred, pred_q8, pred_var_q16):
        # the period nearest x- + w (c - amb - x-), w = ivar / (ivar + lvar) (x256): the
        # prediction and this frame's coarse estimate weighed by their variances; w = 0 until
        # 2 * acquire arrivals have measured them. The prediction x- and its variance ivar:
        # the outside one if given (pred_q8 >= 0), else the track's own. The coarse
        # estimate's errors are Laplace-tailed (measured in the twin: -log p linear in |e| from 1
        # to 6 sigma), and between two periods a Laplace likelihood weighs as a Gaussian of
        # variance lvar = sigma P / (2 sqrt 2) would: wider than var while sigma < P / 2.8
        iv = self.ivar_q8
        if pred_q8 >= 0:
            pred = pred_q8
            iv = pred_var_q16
        per = self.period_q8
        v = self.var_q8
        d = c - self.amb_q8 - pred
        t = iv + v + 1
        if d * d <= 16 * t:
            lv = isqrt(v) * ((per * 181) >> 9)  # 181 / 512: 1 / (2 sqrt 2)
            if lv > v:
                t += lv - v
        elif 8 * abs(d) < 7 * per:
            # beyond 4 sigma of both but within 7/8 of a period: a coarse estimate astray
            # (5-8 mm), not weighed; about a period or more: the prediction's slip, which the
            # coarse estimate corrects, weighed by var itself
            iv = 0
        # w = 256 iv / t: iv << 8 is a small int (31 bits on the board) below 2^22, beyond it
        # t >> 8 keeps 14 bits of t (the tag hands up to 700 mm^2, ~2.4e7)
        w = (iv << 8) // t if iv < 0x400000 else iv // (t >> 8)
        point = pred + ((d * w) >> 8)
        idx = pick_q8(fine_q8, point, per)
        # the pick's margin: how far the point is from the period boundary (P/2 from idx)
        self.margin_q8 = (per >> 1) - abs(idx - point)
        return idx

    SURE_Z2 = 9
    PLACE_PER_SD = 3

    def _judge(self):
        # settled: locked, and the mean's distance to the nearest period boundary (per/2) over
        # SURE_Z2 ** 0.5 of its standard error sqrt(var / count)
        m = (self.period_q8 >> 1) - abs(self.amb_q8)
        self.settled = self.locked and m > 0 and m * m * self.count > self.SURE_Z2 * self.var_q8

    def _miss(self):
        self.bad += 1
        if self.bad >= self.lost_after:
            self.reset()


class Tracks:
    """A Track per beacon for a tag that ranges several in turn, around a phase-mode Detector
    (any other mode: detect() is the plain Detector.detect, always settled). Allocation-free
    per frame."""

    def __init__(self, detector, ids, offsets_q8=None):
        self.det = detector
        self.ids = list(ids)
        phase = detector.refine in (REFINE_PHASE, REFINE_EDGE_PHASE)
        # each beacon's phase offset (its transducer pair's own shape constant), else the
        # detector's
        if offsets_q8 is not None:
            offs = list(offsets_q8)
        else:
            offs = [detector.phase_offset_q8] * len(self.ids)
        self.tracks = [Track(detector.period_q8, offs[j]) if phase else None
                       for j in range(len(self.ids))]
        self.settled = False  # the last detect's arrival: ok and its period sure (Track.settled)
        self.margin_q8 = 0  # and its pick's distance to the period boundary (Track.margin_q8)
        self.moved = 0  # and Track.moved

    def detect(self, beacon_id, frame, pred_q8=-1, pred_var_q16=0):
        """Detector.detect on one beacon's frame, its period chosen by that beacon's track (and
        pred_q8, an arrival predicted from outside with its variance, if >= 0: Track.step)."""
        t = None
        for j in range(len(self.ids)):
            if self.ids[j] == beacon_id:
                t = self.tracks[j]
        if t is None:
            r = self.det.detect(frame)
            self.settled = r.code == ARRIVAL_OK  # no period to be unsure of
            self.margin_q8 = self.det.period_q8 >> 1
            self.moved = 0
            return r
        r = self.det.detect(frame, 0, -1, True)
        i = t.step(r.code == ARRIVAL_OK, r.fine_q8, r.coarse_q8, pred_q8, pred_var_q16)
        if i >= 0:
            r.index_q8 = i
        self.settled = i >= 0 and t.settled
        self.margin_q8 = t.margin_q8
        self.moved = t.moved
        return r

    def keep_only(self, ids, n):
        """After a fix from ids[:n]: the other beacons' tracks are reset, since their next
        arrival cannot be predicted from one that old."""
        for j in range(len(self.ids)):
            t = self.tracks[j]
            if t is None:
                continue
            used = False
            for k in range(n):
                if ids[k] == self.ids[j]:
                    used = True
            if not used:
                t.reset()
