"""Position filter: an extended Kalman filter on ranges, each fused at its own instant.

State per axis (x, y, z; mm): position, velocity and, with order 3 (the default), acceleration,
laid out derivative by derivative: x, y, z, vx, vy, vz[, ax, ay, az]. The highest derivative is
driven by white noise of spectral density q (order 3: jerk, mm^2/s^5; order 2: acceleration,
mm^2/s^3; q_z for z). Each range is one scalar update at the instant its burst reached the tag
(Bitcraze's Loco positioning fuses each UWB range alike), so the 13.7 ms between a fix's three
ranges is motion, not noise. Before the update the range's innovation y = d - |p - b| is gated
with its variance s = h P h^T + R (chi-square, one degree of freedom: y^2 > gate s is thrown
out: an echo, a period slip). `gated_run[j]` counts slot j's consecutive gated ranges, so the
caller can report a beacon that keeps failing; nis[0], the running mean of y^2 / s, says whether
the model holds (about 1).

Adaptive q (q_max > q_xy, the tag's: q_xy = Q_XY_MIN, q_max = Q_XY_MAX): q in the x-y plane is
the larger of a speed schedule (Q_XY_MIN standing, Q_XY from V_REF_MM_S, growing as v^2 from
V_FAST_MM_S up to V2_CAP Q_XY; below V_REF also Q_XY from an acceleration of A_DEAD_MM_S2 +
A_REF_MM_S2 on: a brake is about to end in a stop; and Q_XY for HOLD_US after the speed was
last over V_REF: a robot just stopped may start again at once) and one lifted by nis (a start,
a turn begun), at most q_max (_adapt): standing the filter averages many ranges, moving it
follows turns and brakes. When a range lifts q, the covariance takes it up as if the new q had
held for the last TAKE_UP_S (_take_up): a start shows in the innovations only once under way,
and a q raised for the next prediction alone left the state as stiff as the start found it
(seen in the twin: a start at 2 m/s^2 along one beacon's direction, its ranges gated out with
the filter 20-40 mm behind).

Soft updates (soft_nis > 0, the tag's SOFT_NIS): a range with y^2 / s beyond soft_nis (inside
the gate) is fused with s scaled by (y^2 / s) / soft_nis, so it moves the state no further than
one at the edge of soft_nis would (a Huber weight): a range a 40 kHz period off that the gate
lets through (its prediction 2-3 mm off) no longer throws a fast filter's velocity off (seen in
the twin: one such range at 1 m/s, the filter 80 mm off 3 fixes later, then restarted).
`update(..., gate=False)` fuses a range the caller knows right although the state misses it
(a carrier track's period moved back: usloc.track), unsoftened.

Why acceleration: a robot that turns or brakes at 2 m/s^2 moves a constant-velocity prediction
by a T^2 / 2 = 1.7 mm off in one beacon's 41 ms, a fifth of a 40 kHz period; measured in the twin
(usloc drive, seed 1, 10 s, 1 m/s on the demo's ellipse) the predicted range is 1.0 mm rms off
with order 3 against 1.8 with order 2, and the filtered xy error 2.5 mm against 3.7.

Board-safe and allocation-free: the state and covariance live in arrays made once (float32 on
a single-precision board, doubles elsewhere), an update makes no object that outlives it (its
float temporaries are boxed on MicroPython: net heap 0, gross measured in tests/test_fuse.py).
Time is the tag's microsecond clock (ints, wrapping at 2^30).

    f = Filter(slots=3)                             # fixed q; the tag's: adaptive (above)
    f.start(t_us, x, y, z, pos_var_mm2, vel_var)     # from a least-squares fix
    ok = f.update(j, t_us, bx, by, bz, d_mm, var_mm2)  # one range of beacon slot j
    f.x[0..n-1], f.P[i * f.n + j], f.t_us             # state at the last update's instant
    f.last[0], f.last[1]                              # its innovation y (mm) and y^2 / s
    f.range_at(t_us, bx, by, bz); f.pick_var(j)       # a range predicted, its variance to pick by
    f.nis[0], f.q_xy[0]                               # mean y^2 / s, the q in use"""
from array import array

from ._mp import const

_MASK = const(0x3FFFFFFF)
# the board's floats: float32 if 1 + 1e-10 rounds to 1 (an STM32 port), else doubles
FLOAT = "f" if 1.0 + 1e-10 == 1.0 else "d"
GATE_CHI2 = 10.83  # 99.9 % of chi-square, 1 degree of freedom
ORDER = 3  # position, velocity, acceleration
Q_XY = 1.0e7  # order 3: white jerk, mm^2/s^5 (order 2: white acceleration, mm^2/s^3)
Q_Z = 1.0e3  # a robot's tag height hardly changes
Q_XY_MIN = 1.0e4  # adaptive q (the tag's filter, order 3): standing,
Q_XY_MAX = 1.0e9  # and at most: a start from rest at 2 m/s^2 taken up within a few ranges
V_REF_MM_S = 400.0  # from this speed on the adaptive q is at least Q_XY
_INV_V_REF2 = 1.0 / (V_REF_MM_S * V_REF_MM_S)
V_FAST_MM_S = 550.0  # from this speed on it grows as Q_XY (v / V_FAST)^2, at most V2_CAP Q_XY
V2_CAP = 10.0  # (1.74 m/s on)
_FAST2 = (V_REF_MM_S / V_FAST_MM_S) ** 2
# and an accelerating robot's acceleration is about to change (a start reaches its speed, a
# brake its stop): from A_DEAD_MM_S2 (a standing filter's estimate: 99 % under 150) q grows as
# the excess squared, Q_XY at A_DEAD + A_REF. Without it a robot braked to a halt left the
# filter sure of a standing robot still decelerating at ~2 m/s^2 (seen in the twin: q at q_min,
# the predictions 2-4 mm off within 0.2 s, the tracks' periods slipping)
A_DEAD_MM_S2 = 300.0
A_REF_MM_S2 = 700.0
_INV_A_REF2 = 1.0 / (A_REF_MM_S2 * A_REF_MM_S2)
# and a robot that has just stopped may start again at once (a corner, a door): q stays at least
# Q_XY for HOLD_US (us) after the filter's speed was last over V_REF_MM_S. Without it a stop
# left q at 1e4-6e4 by the start 0.5 s later, which went unseen for 80-130 ms (the predictions
# 3-7 mm off, handed at 2 mm sd: the twin's stop-and-go slips)
HOLD_US = const(2000000)
NIS_GAIN = 0.25  # weight of a range's y^2 / s in the running mean that lifts q
ADAPT_DECADES = 2.0  # q's decades per unit of that mean above 1
Q_XY_CV = 1.0e5  # the white acceleration of an order-2 filter (usloc drive's comparison)
ACC_VAR = 4.0e6  # a start's acceleration variance, (mm/s^2)^2: (2 m/s^2)^2
SOFT_NIS = 4.0  # the tag's soft_nis: y^2 / s (2 sigma) from which a range's weight falls
MAX_DT_S = 1.0  # a longer gap than this is no prediction: start again
# pick_var: what the model leaves out of a predicted range, for picking its 40 kHz period. A step
# of STEP_MM_S2 in acceleration (a start, a stop) is taken up within ~1 / w, w^6 = q / (R dt) the
# filter's bandwidth (R = 1 mm^2 a range every dt = one slot, 13.744 ms): meanwhile the prediction
# is off by up to STEP / w^2, RANGE_XY of that along a range (the horizontal part of a range's
# direction, 0.3-0.55 on the paper's site): variance _STEP_K q^(-2/3) (q 1e6, braking at 0.3 m/s:
# 3.7 mm^2; q 1e8, at 2 m/s: 0.17), at most STEP_CAP_MM2 (standing, q 1e4: 79; the tracks' coarse
# estimates then decide, 1.2 mm rms there). And a step under way: its innovations grow as t^2,
# so the excess of a slot's last innovation over its variance (y^2 - s, mm^2), EXCESS_GAIN times,
# scaled as the step's (a fast filter has taken it up by the slot's next range)
STEP_MM_S2 = 2000.0
RANGE_XY = 0.4
_STEP_K = (RANGE_XY * STEP_MM_S2) ** 2 * 0.013744 ** (2.0 / 3.0)
STEP_CAP_MM2 = 4.0
EXCESS_GAIN = 6.0
# _take_up: q lifted from q0 to q adds (q' - q0') Q(TAKE_UP_S) in x-y, q' = min(q, TAKE_UP_Q),
# q0' = min(max(q0, TAKE_UP_FLOOR), TAKE_UP_Q). A 2 m/s^2 step seen ~0.1 s late is off by ~10 mm,
# 200 mm/s and 2000 mm/s^2: 1e8 over 0.1 s allows sigma 7 mm, 180 mm/s, 3200 mm/s^2 (q_max's 1e9
# would let the state wander 3x that); below the floor q's lifts are a standing filter's noise
# (nis a mean of chi-square terms), which taken up would keep it restless
TAKE_UP_S = 0.1
TAKE_UP_Q = 1.0e8
TAKE_UP_FLOOR = 3.0e5
_MIN_VAR = 1e-6  # floor of a diagonal entry after an update (float32 rounding)


class Filter:
    def __init__(self, slots=16, q_xy=Q_XY, q_z=Q_Z, gate_chi2=GATE_CHI2, typecode=FLOAT,
                 order=ORDER, q_max=0.0, soft_nis=0.0):
        if order not in (2, 3):
            raise ValueError("order: 2 or 3")
        self.order = order
        n = self.n = 3 * order
        self.q_min = q_xy
        self.q_max = q_max  # > q_xy: q adapts between them (_adapt), else it stays q_xy
        self.q_z = q_z
        self.soft_nis = soft_nis  # > 0: a range's weight falls from this y^2 / s on (update)
        # in arrays, so that an update leaves no new float behind: the q in use (q_xy[0]) and
        # the running mean of y^2 / s (nis[0], see update)
        self.q_xy = array(typecode, [q_xy])
        self.nis = array(typecode, [1.0])
        self.gate_chi2 = gate_chi2
        self.x = array(typecode, [0.0] * n)
        self.P = array(typecode, [0.0] * (n * n))
        self._ph = array(typecode, [0.0] * n)  # P h^T
        self._c = array(typecode, [1.0, 0.0, 0.0])  # F's coefficients: 1, dt, dt^2 / 2
        self.gated_run = array("H", [0] * slots)  # consecutive gated ranges per slot
        self.excess = array(typecode, [0.0] * slots)  # per slot: its last y^2 - s, if > 0 (mm^2)
        self.gated = 0  # ranges gated since start()
        self.accepted = 0
        self.t_us = 0
        self.moving_us = -HOLD_US  # the last instant the speed was over V_REF_MM_S (_adapt)
        self.running = False
        self.last = array(typecode, [0.0, 0.0])  # last y, y^2/s
        self.pred = array(typecode, [0.0, 0.0])  # range_at's range and its variance

    def start(self, t_us, x, y, z, pos_var, vel_var, acc_var=ACC_VAR, moving=False):
        """(Re)start at (x, y, z) mm, at rest (moving: with the velocity and acceleration the
        state has), variances pos_var mm^2, vel_var (mm/s)^2 and (order 3) acc_var (mm/s^2)^2."""
        s = self.x
        p = self.P
        n = self.n
        for i in range(3 if moving else n):
            s[i] = 0.0
        for i in range(n * n):
            p[i] = 0.0
        s[0] = x
        s[1] = y
        s[2] = z
        for i in range(3):
            p[i * (n + 1)] = pos_var
            p[(3 + i) * (n + 1)] = vel_var
            if n == 9:
                p[(6 + i) * (n + 1)] = acc_var
        g = self.gated_run
        for i in range(len(g)):
            g[i] = 0
        self.gated = 0
        self.accepted = 0
        self.t_us = t_us
        self.running = True
        # a start is the least known moment (the robot may be moving): nis as if the
        # innovations had been at the gate (adaptive q: q_max), coming down as they settle
        self.nis[0] = self.gate_chi2
        self.q_xy[0] = self.q_max if self.q_max > self.q_min else self.q_min

    def dt_s(self, t_us):
        """Seconds from the state's instant to t_us (the clock wraps at 2^30 us)."""
        return ((t_us - self.t_us) & _MASK) * 1e-6

    def predict(self, t_us):
        """Move the state and its covariance on to t_us: x = F x, P = F P F^T + Q."""
        dt = self.dt_s(t_us)
        self.t_us = t_us
        if dt == 0.0:
            return
        n = self.n
        s = self.x
        h = 0.5 * dt * dt
        # F: derivative d += dt (d + 1) + dt^2/2 (d + 2), lowest derivative first: each row
        # (column) reads only rows (columns) of higher derivatives, not yet changed
        for r in range(n - 3):
            if r < 3 and n == 9:
                s[r] += dt * s[r + 3] + h * s[r + 6]
            else:
                s[r] += dt * s[r + 3]
        self._move_p(dt, h)
        self._add_q(dt, self.q_xy[0], self.q_z)

    def _move_p(self, dt, h):
        n = self.n
        p = self.P
        for r in range(n - 3):
            two = r < 3 and n == 9
            for col in range(n):
                if two:
                    p[r * n + col] += dt * p[(r + 3) * n + col] + h * p[(r + 6) * n + col]
                else:
                    p[r * n + col] += dt * p[(r + 3) * n + col]
        # the columns: F P F^T is symmetric, so its upper triangle (r <= col) only, then mirrored
        for col in range(n - 3):
            two = col < 3 and n == 9
            for r in range(col + 1):
                if two:
                    p[r * n + col] += dt * p[r * n + col + 3] + h * p[r * n + col + 6]
                else:
                    p[r * n + col] += dt * p[r * n + col + 3]
        for r in range(n):
            for col in range(r):
                p[r * n + col] = p[col * n + r]

    def _add_q(self, dt, q_xy, q_z):
        # white noise q on the highest derivative, exactly discretised: between derivatives a and
        # b (0: position) of one axis, q dt^k / (k (o-1-a)! (o-1-b)!), k = 2 o - 1 - a - b
        n = self.n
        o = self.order
        p = self.P
        pw = self._ph  # scratch: dt^k / (k (o-1-a)! (o-1-b)!) by k, 1..5
        for k in range(1, 2 * o):
            pw[k] = dt ** k / k
        if o == 3:
            pw[5] /= 4.0  # a = b = 0: 2! 2!
            pw[4] /= 2.0  # a + b = 1: 2! 1!
            # k = 3 comes from (0, 2) with 2! and from (1, 1) with 1: told apart below
        for i in range(3):
            q = q_z if i == 2 else q_xy
            for a in range(o):
                for b in range(a, o):
                    k = 2 * o - 1 - a - b
                    v = q * pw[k]
                    if o == 3 and a == 0 and b == 2:
                        v /= 2.0
                    p[(3 * a + i) * n + 3 * b + i] += v
                    if a != b:
                        p[(3 * b + i) * n + 3 * a + i] += v

    def _adapt(self):
        # q (adaptive, q_max > q_min): the larger of two, at most q_max. The speed's: from q_min
        # standing to Q_XY at V_REF_MM_S, q_min + (Q_XY - q_min) min(1, v^2 / V_REF^2), then
        # from V_FAST_MM_S on Q_XY min(V2_CAP, v^2 / V_FAST^2) (a standing robot does not
        # accelerate; a moving one turns and brakes, the faster the harder: the jerk of a path
        # driven faster grows as v^3); below V_REF the acceleration's excess over A_DEAD_MM_S2
        # in units of A_REF_MM_S2, squared, where it is the larger, and Q_XY within HOLD_US of
        # the last speed over V_REF. The innovations': q_min 10^(ADAPT_DECADES (nis - 1)) (a
        # start or a turn begun lifts nis)
        m = self.nis[0]
        q0 = self.q_min
        q = q0 * 10.0 ** (ADAPT_DECADES * (m - 1.0)) if m > 1.0 else q0
        s = self.x
        v2 = (s[3] * s[3] + s[4] * s[4]) * _INV_V_REF2
        t = self.t_us
        if v2 > 1.0:
            self.moving_us = t
        g = v2
        if (t - self.moving_us) & _MASK < HOLD_US:
            g = 1.0
        else:  # pinned HOLD_US back: the age never wraps past 2^30 us into a hold
            self.moving_us = (t - HOLD_US) & _MASK
        if self.order == 3:
            a = (s[6] * s[6] + s[7] * s[7]) ** 0.5 - A_DEAD_MM_S2
            if a > 0.0 and a * a * _INV_A_REF2 > g:
                g = a * a * _INV_A_REF2
        qv = q0 + (Q_XY - q0) * (g if g < 1.0 else 1.0)
        v2 *= _FAST2
        if v2 > 1.0:
            qv = Q_XY * (v2 if v2 < V2_CAP else V2_CAP)
        if qv > q:
            q = qv
        self.q_xy[0] = q if q < self.q_max else self.q_max

    def range_at(self, t_us, bx, by, bz, with_var=True):
        """The range (mm) to beacon (bx, by, bz) the state predicts at t_us (state unchanged);
        its variance (mm^2, if with_var) goes to self.pred[1], the range to self.pred[0]."""
        dt = self.dt_s(t_us)
        n = self.n
        o = self.order
        s = self.x
        p = self.P
        c = self._c
        c[1] = dt
        c[2] = 0.5 * dt * dt
        u = self._ph
        for i in range(3):
            v = s[i]
            for e in range(1, o):
                v += c[e] * s[3 * e + i]
            u[i] = v
        u[0] -= bx
        u[1] -= by
        u[2] -= bz
        r = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) ** 0.5
        pr = self.pred
        pr[0] = r
        pr[1] = 0.0
        if r == 0.0 or not with_var:
            return r
        # g = F^T h^T (h = (u, 0, ...) at the predicted position): g[3a + i] = c[a] u_i; the
        # variance g^T P g, its symmetric half twice
        for i in range(3):
            u[i] /= r
            for a in range(1, o):
                u[3 * a + i] = c[a] * u[i]
        for k in range(n):
            v = 0.5 * p[k * n + k] * u[k]
            for m in range(k + 1, n):
                v += p[k * n + m] * u[m]
            pr[1] += 2.0 * u[k] * v
        # + Q's position block: q dt^(2o-1) / ((2o-1) ((o-1)!)^2)
        k = 2 * o - 1
        f = k * 4 if o == 3 else k
        pr[1] += (self.q_xy[0] * (u[0] * u[0] + u[1] * u[1]) + self.q_z * u[2] * u[2]) \
            * dt ** k / f
        return r

    def pick_var(self, j):
        """The variance (mm^2) to pick the period of slot j's range by range_at's prediction
        (called just before, with its variance): that variance times nis[0] (the innovations'
        measured ratio to theirs), plus an acceleration step's, c STEP_CAP_MM2 with
        c = min(1, _STEP_K q^(-2/3) / STEP_CAP_MM2), and c EXCESS_GAIN times the excess of slot j's
        last innovation."""
        c = _STEP_K * self.q_xy[0] ** (-2.0 / 3.0) / STEP_CAP_MM2
        if c > 1.0:
            c = 1.0
        return self.pred[1] * self.nis[0] + c * (STEP_CAP_MM2 + EXCESS_GAIN * self.excess[j])

    def update(self, j, t_us, bx, by, bz, d_mm, var_mm2, gate=True, judge_var=0.0):
        """Range d_mm (variance var_mm2) of the beacon at (bx, by, bz) in slot j, reaching the tag
        at t_us: predict to t_us, gate (unless not gate: a range known right that the state is
        known to miss), fuse. judge_var > 0: the innovation enters the mean y^2 / s (nis, the
        adaptive q) and the slot's excess (pick_var) as if the range's variance were judge_var,
        not var_mm2 (a range widened to either of two 40 kHz periods is fused so, but it is
        still the evidence of a turn or a start begun). False: gated (the state only
        predicted)."""
        self.predict(t_us)
        n = self.n
        s = self.x
        p = self.P
        ph = self._ph
        dx = s[0] - bx
        dy = s[1] - by
        dz = s[2] - bz
        r = (dx * dx + dy * dy + dz * dz) ** 0.5
        if r == 0.0:
            return False
        ux = dx / r
        uy = dy / r
        uz = dz / r
        for i in range(n):  # P h^T, h = (u, 0, ...)
            ph[i] = p[i * n] * ux + p[i * n + 1] * uy + p[i * n + 2] * uz
        sv = ph[0] * ux + ph[1] * uy + ph[2] * uz + var_mm2
        y = d_mm - r
        last = self.last
        last[0] = y
        nis = y * y / sv
        last[1] = nis
        sj = sv - var_mm2 + judge_var if judge_var > 0.0 else sv
        self.excess[j] = y * y - sj if y * y > sj else 0.0  # (pick_var), a gated range's too
        # nis: the running mean of y^2 / s (a gated range's at the gate; s with judge_var if
        # given), weight NIS_GAIN: about 1 while the model holds
        g = self.gate_chi2
        m = self.nis
        jn = y * y / sj
        m[0] += ((jn if jn < g else g) - m[0]) * NIS_GAIN
        q0 = self.q_xy[0]  # for _take_up
        if self.q_max > self.q_min:
            self._adapt()
        if nis > g and gate:
            self.gated_run[j] += 1
            self.gated += 1
            self._take_up(q0)  # the ranges of a start a stiff filter lags behind are gated
            return False
        self.gated_run[j] = 0
        self.accepted += 1
        soft = self.soft_nis
        if nis > soft > 0.0 and gate:
            # beyond soft_nis, s grows with y^2 (Huber): a range off by a period that got within
            # the gate moves the state as far as one at y^2 / s = soft_nis would, no further
            sv *= nis / soft
        a = y / sv
        for i in range(n):
            s[i] += ph[i] * a
        # P -= (P h^T)(P h^T)^T / s, both halves from the same product: symmetric by construction
        for i in range(n):
            k = ph[i] / sv
            for m in range(i, n):
                v = p[i * n + m] - k * ph[m]
                p[i * n + m] = v
                p[m * n + i] = v
            if p[i * (n + 1)] < _MIN_VAR:
                p[i * (n + 1)] = _MIN_VAR
        self._take_up(q0)
        return True

    def _take_up(self, q0):
        # q lifted from q0 by this range: P += (q' - q0') Q(TAKE_UP_S) (TAKE_UP_Q above), as if
        # the lifted q had held since TAKE_UP_S before (x-y only)
        q = self.q_xy[0]
        if q0 < TAKE_UP_FLOOR:
            q0 = TAKE_UP_FLOOR
        dq = (q if q < TAKE_UP_Q else TAKE_UP_Q) - (q0 if q0 < TAKE_UP_Q else TAKE_UP_Q)
        if dq > 0.0:
            self._add_q(TAKE_UP_S, dq, 0.0)
