"""Simulated range streams for usloc.fuse, and an independent numpy reference of the same filter
(matrix form, Joseph covariance update): the tests compare usloc.fuse with it."""
import math

import numpy as np

PAPER = [(0.0, 0.0, 0.0), (1800.0, 0.0, 0.0), (900.0, 1500.0, 0.0)]
SLOT_US = 13744  # one beacon's capture slot (t0 + 2700 x 4 us)


def q_block(q, dt, order=2):
    """One axis' Q, the textbook tables: white acceleration (order 2), white jerk (order 3)."""
    if order == 2:
        return q * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]])
    return q * np.array([[dt ** 5 / 20, dt ** 4 / 8, dt ** 3 / 6],
                         [dt ** 4 / 8, dt ** 3 / 3, dt ** 2 / 2],
                         [dt ** 3 / 6, dt ** 2 / 2, dt]])


def process_q(q_xy, q_z, dt, order=2):
    """3 order x 3 order Q, state (x, y, z, vx, vy, vz[, ax, ay, az])."""
    n = 3 * order
    out = np.zeros((n, n))
    for i, q in enumerate((q_xy, q_xy, q_z)):
        b = q_block(q, dt, order)
        idx = [i + 3 * d for d in range(order)]
        for a, ia in enumerate(idx):
            for c, ic in enumerate(idx):
                out[ia, ic] = b[a, c]
    return out


def transition(dt, order=2):
    n = 3 * order
    F = np.eye(n)
    F[0:3, 3:6] = dt * np.eye(3)
    if order == 3:
        F[3:6, 6:9] = dt * np.eye(3)
        F[0:3, 6:9] = dt * dt / 2 * np.eye(3)
    return F


class Reference:
    """The filter as matrices: x- = F x, P- = F P F^T + Q; H = [u^T, 0]; gate y^2 > g S;
    K = P- H^T / S, P = (I - K H) P- (I - K H)^T + K R K^T."""

    def __init__(self, q_xy, q_z, gate_chi2, order=2, q_max=0.0, adapt=None, soft=0.0):
        self.soft = soft  # > 0: S scaled by (y^2 / S) / soft beyond it (a Huber weight)
        self.q = (q_xy, q_z)
        self.q_min = q_xy
        self.q_max = q_max  # > q_xy: adaptive, adapt = (q at speed, v_ref, gain, decades, v_fast,
        # v2_cap, take_up_s, take_up_q, take_up_floor, a_dead, a_ref, hold_us)
        self.adapt = adapt
        self.moving_us = None  # the last instant the speed was over v_ref (None: not yet)
        self.nis = 1.0
        self.gate = gate_chi2
        self.order = order
        self.n = 3 * order
        self.x = np.zeros(self.n)
        self.P = np.zeros((self.n, self.n))
        self.t_us = 0
        self.excess = {}  # per slot: the last y^2 - S, if > 0

    def start(self, t_us, xyz, pos_var, vel_var, acc_var=4.0e6, moving=False):
        self.nis = self.gate  # adaptive: q_max at a start
        self.q = (self.q_max if self.q_max > self.q_min else self.q_min, self.q[1])
        if not moving:  # moving: the velocity and acceleration stay
            self.x = np.zeros(self.n)
        self.x[:3] = xyz
        self.P = np.diag(([pos_var] * 3 + [vel_var] * 3 + [acc_var] * 3)[:self.n])
        self.t_us = t_us

    def _predicted(self, t_us, b):
        dt = ((t_us - self.t_us) & 0x3FFFFFFF) * 1e-6
        F = transition(dt, self.order)
        x = F @ self.x
        P = F @ self.P @ F.T + process_q(*self.q, dt, self.order)
        diff = x[:3] - np.asarray(b)
        r = np.linalg.norm(diff)
        return x, P, r, np.concatenate([diff / r, np.zeros(self.n - 3)])[None, :]

    def pick_var(self, t_us, b, j, step_k, step_cap, gain):
        """The variance to pick a period by: the predicted range's h P- h^T times the mean
        y^2 / S, plus c (step_cap + gain excess[j]), c = min(1, step_k q^(-2/3) / step_cap)."""
        _x, P, _r, H = self._predicted(t_us, b)
        c = min(1.0, step_k * self.q[0] ** (-2.0 / 3.0) / step_cap)
        return float((H @ P @ H.T)[0, 0]) * self.nis + c * (step_cap
                                                            + gain * self.excess.get(j, 0.0))

    def update(self, t_us, b, d, var, gate=True, j=0, judge_var=0.0):
        self.x, self.P, r, H = self._predicted(t_us, b)
        self.t_us = t_us
        S = float((H @ self.P @ H.T)[0, 0]) + var
        y = d - r
        Sj = S - var + judge_var if judge_var > 0.0 else S  # judge_var > 0: y judged with it
        self.excess[j] = y * y - Sj if y * y > Sj else 0.0
        q0 = self.q[0]
        if self.q_max > self.q_min:
            self._adapt(y * y / Sj)
        nis = y * y / S
        if nis > self.gate and gate:
            self._take_up(q0)
            return False
        if gate and 0.0 < self.soft < nis:
            var = S * nis / self.soft - (S - var)  # the measurement variance that makes S so
            S = S * nis / self.soft
        K = self.P @ H.T / S
        self.x = self.x + K[:, 0] * y
        A = np.eye(self.n) - K @ H
        self.P = A @ self.P @ A.T + var * (K @ K.T)
        self._take_up(q0)
        return True

    def _take_up(self, q0):
        # q lifted by this range: P += (q' - q0') Q(take_up_s) in x and y, q' = min(q, take_up_q),
        # q0' = min(max(q0, floor), take_up_q)
        if self.adapt is None:
            return
        take_s, take_q, floor = self.adapt[6:9]
        dq = min(self.q[0], take_q) - min(max(q0, floor), take_q)
        if dq > 0.0:
            self.P = self.P + process_q(dq, 0.0, take_s, self.order)

    def _adapt(self, nis):
        # the next prediction's q: max(speed schedule, q_min 10^(decades (m - 1))), m the
        # running mean of min(nis, gate); the speed that of the state predicted to this range
        q_moving, v_ref, gain, decades, v_fast, v2_cap = self.adapt[:6]
        a_dead, a_ref, hold_us = self.adapt[9:12]
        self.nis += (min(nis, self.gate) - self.nis) * gain
        by_nis = self.q_min * 10.0 ** (decades * max(self.nis - 1.0, 0.0))
        v2 = float(np.hypot(self.x[3], self.x[4])) ** 2
        # below v_ref, the acceleration's excess over a_dead in units of a_ref if larger
        g = v2 / v_ref ** 2
        if v2 > v_ref ** 2:
            self.moving_us = self.t_us
        if self.moving_us is not None and self.t_us - self.moving_us < hold_us:
            g = 1.0  # the speed was over v_ref less than hold_us ago: q_moving at least
        if self.order == 3:
            g = max(g, (max(float(np.hypot(self.x[6], self.x[7])) - a_dead, 0.0) / a_ref) ** 2)
        by_speed = self.q_min + (q_moving - self.q_min) * min(1.0, g)
        if v2 > v_fast ** 2:  # faster: growing as v^2, at most v2_cap q_moving
            by_speed = q_moving * min(v2_cap, v2 / v_fast ** 2)
        self.q = (min(max(by_nis, by_speed), self.q_max), self.q[1])


def random_walk(rng, n, q_xy, q_z, start=(900.0, 500.0, 2720.0), v0=(0.0, 0.0, 0.0),
                slot_us=SLOT_US, order=2, a0=(0.0, 0.0, 0.0)):
    """n states of the filter's own model (white noise on the highest derivative, exactly
    discretised), one per range slot: (t_us, state) rows."""
    x = np.array((list(start) + list(v0) + list(a0))[:3 * order], float)
    dt = slot_us * 1e-6
    F = transition(dt, order)
    m = 3 * order
    L = np.linalg.cholesky(process_q(q_xy, q_z, dt, order) + 1e-12 * np.eye(m))
    out = []
    for k in range(n):
        out.append(((k + 1) * slot_us, x.copy()))
        x = F @ x + L @ rng.standard_normal(m)
    return out


def ranges(rng, states, sigma_mm, beacons=PAPER):
    """One range a slot, the beacons in turn: (slot j, t_us, beacon xyz, range mm) rows."""
    rows = []
    for k, (t, s) in enumerate(states):
        j = k % len(beacons)
        d = math.dist(s[:3], beacons[j]) + rng.normal(0.0, sigma_mm)
        rows.append((j, t, beacons[j], d))
    return rows


def circle(n, speed_mm_s, radius_mm=400.0, centre=(900.0, 500.0), z=2720.0, slot_us=SLOT_US):
    """n states on a circle driven at speed (its centripetal acceleration v^2 / r), one per
    range slot: (t_us, state) rows."""
    w = speed_mm_s / radius_mm
    out = []
    for k in range(n):
        t = (k + 1) * slot_us
        a = w * t * 1e-6
        out.append((t, np.array([centre[0] + radius_mm * math.cos(a),
                                 centre[1] + radius_mm * math.sin(a), z,
                                 -speed_mm_s * math.sin(a), speed_mm_s * math.cos(a), 0.0])))
    return out


def line(n, speed_mm_s, start=(-300.0, 500.0), z=2720.0, slot_us=SLOT_US):
    """n states on a straight line along x at a constant speed."""
    return [((k + 1) * slot_us, np.array([start[0] + speed_mm_s * (k + 1) * slot_us * 1e-6,
                                          start[1], z, speed_mm_s, 0.0, 0.0]))
            for k in range(n)]


def start_stop(stand_s=1.0, accel_mm_s2=2000.0, ramp_s=0.5, rest_s=1.0, start=(900.0, 500.0),
               z=2720.0, slot_us=SLOT_US, starts=1):
    """A robot standing stand_s, then along x at accel for ramp_s and braking at accel to rest
    (a start and a stop, 2 m/s^2 steps), resting rest_s, starts times over (each leg on from
    the last): (t_us, (x, y, z)) rows, one a slot."""
    d = 0.5 * accel_mm_s2 * ramp_s * ramp_s
    leg_s = 2 * ramp_s + rest_s
    out = []
    for k in range(int((stand_s + starts * leg_s) / (slot_us * 1e-6))):
        t = (k + 1) * slot_us
        legs, u = divmod(t * 1e-6 - stand_s, leg_s)
        if legs < 0:
            x = 0.0
        elif u < ramp_s:
            x = 0.5 * accel_mm_s2 * u * u
        elif u < 2 * ramp_s:
            x = 2 * d - 0.5 * accel_mm_s2 * (2 * ramp_s - u) ** 2
        else:
            x = 2 * d
        out.append((t, (start[0] + x + 2 * d * max(legs, 0), start[1], z)))
    return out
