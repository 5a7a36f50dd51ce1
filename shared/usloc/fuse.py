"""Position filter: an extended Kalman filter on ranges, each fused at its own instant.

State x, y, z (mm) and their velocities vx, vy, vz (mm/s), constant velocity driven by white
acceleration noise of spectral density q (mm^2/s^3; q_z for z). Each range is one scalar update
at the instant its burst reached the tag (Bitcraze's Loco positioning fuses each UWB range
alike), so the 13.7 ms between a fix's three ranges is motion, not noise. Before the update the
range's innovation y = d - |p - b| is gated with its variance s = h P h^T + R (chi-square, one
degree of freedom: y^2 > gate s is thrown out: an echo, a period slip). `gated_run[j]` counts
slot j's consecutive gated ranges, so the caller can report a beacon that keeps failing.

Board-safe and allocation-free: the state and covariance live in arrays made once (float32 on
a single-precision board, doubles elsewhere), an update makes no object that outlives it (its
float temporaries are boxed on MicroPython: net heap 0, gross measured in tests/test_fuse.py).
Time is the tag's microsecond clock (ints, wrapping at 2^30).

    f = Filter(slots=3)
    f.start(t_us, x, y, z, pos_var_mm2, vel_var)     # from a least-squares fix
    ok = f.update(j, t_us, bx, by, bz, d_mm, var_mm2)  # one range of beacon slot j
    f.x[0..5], f.P[i * 6 + j], f.t_us                 # state at the last update's instant
    f.last[0], f.last[1]                              # its innovation y (mm) and y^2 / s"""
from array import array

from ._mp import const

_MASK = const(0x3FFFFFFF)
# the board's floats: float32 if 1 + 1e-10 rounds to 1 (an STM32 port), else doubles
FLOAT = "f" if 1.0 + 1e-10 == 1.0 else "d"
GATE_CHI2 = 10.83  # 99.9 % of chi-square, 1 degree of freedom
Q_XY = 1.0e5  # white acceleration, mm^2/s^3: the velocity wanders ~0.3 m/s in a second
Q_Z = 1.0e3  # a robot's tag height hardly changes
MAX_DT_S = 1.0  # a longer gap than this is no prediction: start again
_MIN_VAR = 1e-6  # floor of a diagonal entry after an update (float32 rounding)


class Filter:
    def __init__(self, slots=16, q_xy=Q_XY, q_z=Q_Z, gate_chi2=GATE_CHI2, typecode=FLOAT):
        self.q_xy = q_xy
        self.q_z = q_z
        self.gate_chi2 = gate_chi2
        self.x = array(typecode, [0.0] * 6)
        self.P = array(typecode, [0.0] * 36)
        self._ph = array(typecode, [0.0] * 6)  # P h^T
        self.gated_run = array("H", [0] * slots)  # consecutive gated ranges per slot
        self.gated = 0  # ranges gated since start()
        self.accepted = 0
        self.t_us = 0
        self.running = False
        self.last = array(typecode, [0.0, 0.0])  # last y, y^2/s
        self.pred = array(typecode, [0.0, 0.0])  # range_at's range and its variance

    def start(self, t_us, x, y, z, pos_var, vel_var):
        """(Re)start at (x, y, z) mm, at rest, variances pos_var mm^2 and vel_var (mm/s)^2."""
        s = self.x
        s[0] = x
        s[1] = y
        s[2] = z
        p = self.P
        for i in range(36):
            p[i] = 0.0
        for i in range(3):
            s[3 + i] = 0.0
            p[i * 7] = pos_var
            p[(3 + i) * 7] = vel_var
        g = self.gated_run
        for i in range(len(g)):
            g[i] = 0
        self.gated = 0
        self.accepted = 0
        self.t_us = t_us
        self.running = True

    def dt_s(self, t_us):
        """Seconds from the state's instant to t_us (the clock wraps at 2^30 us)."""
        return ((t_us - self.t_us) & _MASK) * 1e-6

    def predict(self, t_us):
        """Move the state and its covariance on to t_us."""
        dt = self.dt_s(t_us)
        self.t_us = t_us
        if dt == 0.0:
            return
        s = self.x
        p = self.P
        for i in range(3):
            s[i] += dt * s[3 + i]
        # P = F P F^T + Q, F = [[I, dt I], [0, I]]: Ppp += dt (Ppv + Ppv^T) + dt^2 Pvv first
        # (the old Ppv), then Ppv += dt Pvv; Pvv is unchanged by F
        for i in range(3):
            for j in range(i, 3):
                v = p[i * 6 + j] + dt * (p[i * 6 + 3 + j] + p[j * 6 + 3 + i]
                                         + dt * p[(3 + i) * 6 + 3 + j])
                p[i * 6 + j] = v
                p[j * 6 + i] = v
        for i in range(3):
            for j in range(3):
                v = p[i * 6 + 3 + j] + dt * p[(3 + i) * 6 + 3 + j]
                p[i * 6 + 3 + j] = v
                p[(3 + j) * 6 + i] = v
        # white acceleration: q [dt^3/3, dt^2/2; dt^2/2, dt] on each axis' (position, velocity)
        for i in range(3):
            q = self.q_z if i == 2 else self.q_xy
            p[i * 7] += q * dt * dt * dt / 3.0
            v = q * dt * dt / 2.0
            p[i * 6 + 3 + i] += v
            p[(3 + i) * 6 + i] += v
            p[(3 + i) * 7] += q * dt

    def range_at(self, t_us, bx, by, bz):
        """The range (mm) to beacon (bx, by, bz) the state predicts at t_us (state unchanged);
        its variance (mm^2) goes to self.pred[1], the range to self.pred[0]."""
        dt = self.dt_s(t_us)
        s = self.x
        p = self.P
        u = self._ph
        u[0] = s[0] + dt * s[3] - bx
        u[1] = s[1] + dt * s[4] - by
        u[2] = s[2] + dt * s[5] - bz
        r = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) ** 0.5
        pr = self.pred
        pr[0] = r
        pr[1] = 0.0
        if r == 0.0:
            return r
        for i in range(3):
            u[i] /= r
        # u^T (Ppp + dt (Ppv + Ppv^T) + dt^2 Pvv) u + the white acceleration's q dt^3 / 3
        for i in range(3):
            for j in range(3):
                pr[1] += u[i] * u[j] * (p[i * 6 + j] + dt * (p[i * 6 + 3 + j] + p[j * 6 + 3 + i]
                                                             + dt * p[(3 + i) * 6 + 3 + j]))
        pr[1] += (self.q_xy * (u[0] * u[0] + u[1] * u[1]) + self.q_z * u[2] * u[2]) \
            * dt * dt * dt / 3.0
        return r

    def update(self, j, t_us, bx, by, bz, d_mm, var_mm2):
        """Range d_mm (variance var_mm2) of the beacon at (bx, by, bz) in slot j, reaching the tag
        at t_us: predict to t_us, gate, fuse. False: gated (the state only predicted)."""
        self.predict(t_us)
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
        for i in range(6):  # P h^T, h = (u, 0, 0, 0)
            ph[i] = p[i * 6] * ux + p[i * 6 + 1] * uy + p[i * 6 + 2] * uz
        sv = ph[0] * ux + ph[1] * uy + ph[2] * uz + var_mm2
        y = d_mm - r
        last = self.last
        last[0] = y
        last[1] = y * y / sv
        if last[1] > self.gate_chi2:
            self.gated_run[j] += 1
            self.gated += 1
            return False
        self.gated_run[j] = 0
        self.accepted += 1
        a = y / sv
        for i in range(6):
            s[i] += ph[i] * a
        # P -= (P h^T)(P h^T)^T / s, both halves from the same product: symmetric by construction
        for i in range(6):
            k = ph[i] / sv
            for m in range(i, 6):
                v = p[i * 6 + m] - k * ph[m]
                p[i * 6 + m] = v
                p[m * 6 + i] = v
            if p[i * 7] < _MIN_VAR:
                p[i * 7] = _MIN_VAR
        return True
