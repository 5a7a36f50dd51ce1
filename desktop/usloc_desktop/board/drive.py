"""`usloc drive`: the robot follows a trajectory in the twin while the real tag application runs
on the virtual board (the schedule the tag really runs), and the fixes are compared with the
world's truth at each fix's epoch.

A trajectory is time -> (x, y) mm at the site's tag plane, linear between samples
(`Path.position(t_us)` as world_server.Trajectory). Built-in paths (`builtin`): `line` (out and
back through the beacons' centroid, braking and starting at 2 m/s^2 at each end), `ellipse`
(the demo's), `circle`, `square` (1.2 m a side, 90 degree turns at full speed on arcs taken
at 2 m/s^2 sideways), `stop-and-go` (the square's corners sharp, a stop of 0.5 s at each,
braking and starting at 2 m/s^2). `load_csv`
reads `t_s,x_mm,y_mm` rows (a header line). Either over a flat floor (the site's plane_z_mm) or
one uneven by up to +-floor_mm (`usloc drive --floor-mm`: the tag rides it, Path).

Each fix's truth: the least-squares fix ($USLOC) against the robot at the mean of its ranges'
instants (each burst's arrival at the tag, as the world renders it: world_server.arrival_us);
the tag's range filter ($USKF) at its epoch (the instant of its last range; the tag stamps each
range at its arrival, "range_epoch": "arrival", unless told otherwise). `kf_on_fixes` is what
a user would bolt on instead: a constant-velocity Kalman filter on the least-squares
positions."""
import csv
import math

import numpy as np

from ..errors import InputError
from .world_server import arrival_us
from usloc import coverage

ACCEL_MM_S2 = 2000.0  # braking and starting of the built-in paths
DWELL_S = 0.5  # stop-and-go: the stop at each corner
SAMPLE_S = 0.002  # built-in paths sampled every 2 ms, linear between
PATHS = ("line", "ellipse", "circle", "square", "stop-and-go")
HALF_PERIOD_MM = 4.3  # half a 40 kHz period at 20 C: a range further off is a period slip
MIN_RADIUS_MM = 50.0  # a built-in path's radius (0.3 of the coverage's), at least
# Path's uneven floor: one wave a metre along x and y (DIN 18202's flatness tolerance for finished
# floors is 4 mm under a 1 m straightedge)
FLOOR_WAVE_MM = 1000.0
_FLOOR_K = 2.0 * math.pi / FLOOR_WAVE_MM  # its wavenumber, rad/mm


FIRST_FIX_S = 30.0  # the deployed tag app's first fix, or it did not start (the twin: ~1 s)


class TrajectoryError(InputError):
    """A trajectory file that cannot be driven: one line, exit code 2."""


class DriveError(InputError):
    """The tag app on the virtual board gave no fix (it did not start: a traceback on its port),
    so there are no figures: one line, exit code 2, not a table of zeros."""


class Path:
    """Samples (t_s, x_mm, y_mm) at z_mm; linear between, the last held after the end. floor_mm:
    the floor under the robot uneven by up to +-floor_mm, z_mm + floor_mm sin(2 pi x / W)
    sin(2 pi y / W), W = FLOOR_WAVE_MM (the tag rides it; 0: flat)."""

    def __init__(self, t_s, x_mm, y_mm, z_mm, floor_mm=0.0):
        self.t = np.asarray(t_s, float)
        self.x = np.asarray(x_mm, float)
        self.y = np.asarray(y_mm, float)
        self.z_mm = float(z_mm)
        self.floor_mm = float(floor_mm)
        self.duration_s = float(self.t[-1] - self.t[0])

    def position(self, t_us):
        t = self.t[0] + t_us * 1e-6
        x = float(np.interp(t, self.t, self.x))
        y = float(np.interp(t, self.t, self.y))
        return x, y, self.z_mm + self.floor_mm * math.sin(_FLOOR_K * x) * math.sin(_FLOOR_K * y)


def _centre(site):
    xs = [b.x_mm for b in site.beacons]
    ys = [b.y_mm for b in site.beacons]
    return sum(xs) / len(xs), sum(ys) / len(ys)


def _radius(site, frac):
    # frac of the distance from the beacons' centroid to the nearest beacon round it: the edge
    # of the triple coverage (a beacon within a quarter of the farthest one's distance hangs over
    # the middle, not the edge: a radius from it had made every leg 0 mm and `_polyline` loop)
    cx, cy = _centre(site)
    d = [math.hypot(b.x_mm - cx, b.y_mm - cy) for b in site.beacons]
    r = frac * min(v for v in d if 4 * v > max(d)) if max(d) > 0.0 else 0.0
    if r < MIN_RADIUS_MM:
        raise InputError("--path: the site's beacons are within %.0f mm of their centroid: no "
                         "room for a built-in path (--trajectory)" % (r / frac))
    return r


def _ramp_s(length, v, a=ACCEL_MM_S2):
    """Distance along a leg of `length` driven from rest to rest (accelerate, cruise, brake at
    a): s(t) samples, and the leg's duration."""
    ta = v / a
    da = 0.5 * a * ta * ta
    if 2 * da > length:  # never reaches v
        ta = math.sqrt(length / a)
        v = a * ta
        da = length / 2
    tc = (length - 2 * da) / v
    total = 2 * ta + tc
    t = np.arange(0.0, total, SAMPLE_S)
    s = np.where(t < ta, 0.5 * a * t * t,
                 np.where(t < ta + tc, da + v * (t - ta),
                          length - 0.5 * a * np.square(np.maximum(total - t, 0))))
    return t, s, total


def _polyline(points, v, seconds, stops):
    """A closed polyline driven at v; stops: rest at each corner (ramps at ACCEL, DWELL_S)."""
    ts, xs, ys = [], [], []
    t0 = 0.0
    k = 0
    while t0 <= seconds:
        a = points[k % len(points)]
        b = points[(k + 1) % len(points)]
        n = math.hypot(b[0] - a[0], b[1] - a[1])
        k += 1
        if n == 0.0:
            continue
        if stops:
            t, s, total = _ramp_s(n, v)
            t = np.concatenate([t, [total, total + DWELL_S]])
            s = np.concatenate([s, [n, n]])
            total += DWELL_S
        else:
            total = n / v
            t = np.arange(0.0, total, SAMPLE_S)
            s = v * t
        f = s / n
        ts.append(t0 + t)
        xs.append(a[0] + f * (b[0] - a[0]))
        ys.append(a[1] + f * (b[1] - a[1]))
        t0 += total
    return np.concatenate(ts), np.concatenate(xs), np.concatenate(ys)


def builtin(name, site, speed_mm_s, seconds, floor_mm=0.0):
    """A built-in path (PATHS) about the beacons' centroid, inside the triple coverage, over a
    floor uneven by up to +-floor_mm (Path)."""
    cx, cy = _centre(site)
    z = site.plane_z_mm if site.plane_z_mm is not None else 2720.0
    v = speed_mm_s

    def path(t, x, y):
        return Path(t, x, y, z, floor_mm)

    if v == 0.0:
        return path([0.0, seconds], [cx, cx], [cy, cy])
    r = _radius(site, 0.3)
    if name in ("circle", "ellipse"):
        xs = [b.x_mm for b in site.beacons]
        ys = [b.y_mm for b in site.beacons]
        # the ellipse: the demo's (0.3 of the beacons' spread each way)
        ax, ay = (r, r) if name == "circle" else (0.3 * (max(xs) - min(xs)),
                                                  0.3 * (max(ys) - min(ys)))
        circ = math.pi * (3 * (ax + ay) - math.sqrt((3 * ax + ay) * (ax + 3 * ay)))
        t = np.arange(0.0, seconds + SAMPLE_S, SAMPLE_S)
        w = 2 * math.pi * v / circ
        return path(t, cx + ax * np.cos(w * t), cy + ay * np.sin(w * t))
    if name == "line":
        pts = [(cx - 1.5 * r, cy), (cx + 1.5 * r, cy)]
        return path(*_polyline(pts, v, seconds, True))
    h = 2 * r  # square paths: 1.2 m a side on the paper's site, inside the triple coverage
    if name == "square":
        # 90 degree turns at full speed on arcs of radius v^2 / ACCEL (2 m/s^2 sideways), at
        # most h (then the turn is harder: said by the path's own numbers)
        rc = min(v * v / ACCEL_MM_S2, h)
        pts = []
        for k, (sx, sy) in enumerate(((1, -1), (1, 1), (-1, 1), (-1, -1))):
            ox, oy = cx + sx * (h - rc), cy + sy * (h - rc)
            a0 = -math.pi / 2 + k * math.pi / 2
            for a in np.linspace(a0, a0 + math.pi / 2, 96):
                pts.append((ox + rc * math.cos(a), oy + rc * math.sin(a)))
        return path(*_polyline(pts, v, seconds, False))
    if name == "stop-and-go":
        pts = [(cx - h, cy - h), (cx + h, cy - h), (cx + h, cy + h), (cx - h, cy + h)]
        return path(*_polyline(pts, v, seconds, True))
    raise InputError("--path: one of %s, got %r" % (", ".join(PATHS), name))


def _row(path, n, row):
    try:
        v = [float(c) for c in row]
    except ValueError:
        v = []
    if len(v) != 3 or not all(math.isfinite(c) for c in v):
        raise TrajectoryError("%s: line %d: expected 3 numbers t_s,x_mm,y_mm, got %r"
                              % (path, n, ",".join(row)))
    return v


def load_csv(path, site, floor_mm=0.0):
    """t_s,x_mm,y_mm rows after a header line (over a floor uneven by up to +-floor_mm: Path);
    TrajectoryError (one line) if unusable."""
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as e:
        raise TrajectoryError("%s: %s" % (path, e))
    if len(rows) < 3:
        raise TrajectoryError("%s: a header line and at least 2 rows of t_s,x_mm,y_mm" % path)
    head = [c.strip() for c in rows[0]]
    if head[:3] != ["t_s", "x_mm", "y_mm"]:
        raise TrajectoryError("%s: header must be t_s,x_mm,y_mm, got %s" % (path, ",".join(head)))
    vals = [(n, _row(path, n, row)) for n, row in enumerate(rows[1:], start=2)
            if any(c.strip() for c in row)]
    z = site.plane_z_mm if site.plane_z_mm is not None else 2720.0
    for (_, a), (n, b) in zip(vals, vals[1:]):
        if b[0] <= a[0]:
            raise TrajectoryError("%s: line %d: time %g s is not after %g s"
                                  % (path, n, b[0], a[0]))
    for n, (t, x, y) in vals:
        if not coverage.covering(site, (x, y, z)):
            raise TrajectoryError("%s: line %d: (%g, %g) mm is outside every beacon's beam"
                                  % (path, n, x, y))
    a = np.array([v for _, v in vals])
    if a[-1, 0] - a[0, 0] < 1.0:
        raise TrajectoryError("%s: lasts %g s; a drive needs at least 1 s"
                              % (path, a[-1, 0] - a[0, 0]))
    return Path(a[:, 0], a[:, 1], a[:, 2], z, floor_mm)


def kf_on_fixes(t_s, xyz, q=None, r_mm=3.0):
    """What a user would bolt on: a constant-velocity Kalman filter per axis on the least-squares
    positions (white acceleration q mm^2/s^3, the fix's noise r_mm per axis). Returns (M, 3)."""
    from usloc import fuse

    q = fuse.Q_XY_CV if q is None else q
    out = np.zeros_like(xyz)
    x = np.zeros((3, 2))
    P = None
    last = None
    for k, (t, p) in enumerate(zip(t_s, xyz)):
        if not np.all(np.isfinite(p)):
            out[k] = np.nan
            continue
        if P is None or t - last > 1.0:
            x[:, 0] = p
            x[:, 1] = 0.0
            P = [np.diag([r_mm ** 2, 1.0e6]) for _ in range(3)]
        else:
            dt = t - last
            F = np.array([[1.0, dt], [0.0, 1.0]])
            Q = q * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]])
            for i in range(3):
                x[i] = F @ x[i]
                Pi = F @ P[i] @ F.T + Q
                s = Pi[0, 0] + r_mm ** 2
                K = Pi[:, 0] / s
                x[i] = x[i] + K * (p[i] - x[i, 0])
                P[i] = Pi - np.outer(K, Pi[0, :])
        last = t
        out[k] = x[:, 0]
    return out


def drive(world_site, cal_path, path, seed=0, range_epoch="arrival", fix_s=0.04123, log=None):
    """The tag app deployed (the calibrated site at cal_path) on a virtual board whose world
    (world_site, seed) moves the robot along path; returns (fix records, filtered records,
    the frames served). DriveError if no fix came within FIRST_FIX_S."""
    import os
    import tempfile

    from .deploy import deploy
    from .monitor import Monitor
    from .vboard import launch

    fixes = int(path.duration_s / fix_s)
    with tempfile.TemporaryDirectory(prefix="usloc-drive-") as tmp:
        board, server = launch(world_site, os.path.join(tmp, "board"), seed=seed,
                               trajectory=path)
        try:
            deploy(board.device, cal_path,
                   tag_options={"fixes": fixes, "range_epoch": range_epoch},
                   log=log or (lambda m: None))
            mon = Monitor(board.device)
            recs = mon.run(count=2 * fixes, seconds=60 + 2 * path.duration_s,
                           kinds=("fix", "filtered"), first_s=FIRST_FIX_S)
        finally:
            board.close()
            server.close()
    fix = [r for r in recs if r["type"] == "fix"]
    if not fix:
        raise DriveError("the tag app on the virtual board gave no fix in %g s: it did not start "
                         "or stopped at once (%s; a traceback is such garbage)"
                         % (FIRST_FIX_S, mon.summary()))
    kf = {r["seq"]: r for r in recs if r["type"] == "filtered"}
    return fix, kf, list(server.served)


def _figures(err, prefix=""):
    e = np.asarray(err, float)
    xy = np.hypot(e[:, 0], e[:, 1]) if len(e) else np.zeros(0)
    if not len(xy):
        return {prefix + k: None for k in ("xy_rms_mm", "xy_p95_mm", "xy_max_mm", "z_rms_mm")}
    return {prefix + "xy_rms_mm": round(float(np.sqrt(np.mean(xy ** 2))), 3),
            prefix + "xy_p95_mm": round(float(np.percentile(xy, 95)), 3),
            prefix + "xy_max_mm": round(float(xy.max()), 3),
            prefix + "z_rms_mm": round(float(np.sqrt(np.mean(e[:, 2] ** 2))), 3)}


def evaluate(world, path, fix, kf, served):
    """The issue's figures: the filter's at each $USKF epoch, the least-squares fixes' at the
    mean of their ranges' arrivals (lsq_), the bolt-on Kalman filter on them (pkf_); errors are
    taken from the first settled fix on (settling_fixes: the fixes before it), and so are the
    period slips (settling_period_slips: those in the fixes before it, which the tag marked
    settled 0: "may be one period off", docs/protocol.md), the ranges the tag withheld as
    ambiguous picks (ambiguous_ranges) and its invalid least-squares fixes. Fixes whose ranges
    arrived after the path's end are left out: the robot held there stopped at once, as none
    can (the tag's fix count is the path's duration over a fix period, and a site whose first
    scan ranges many beacons runs a few fixes past it)."""
    i = 0
    slips = []  # per fix record: its ranges a period off the truth
    withheld = []  # and its ranges withheld as ambiguous picks (device/tag.py WITHHELD)
    rows = []
    for r in fix:
        n = len(r["beacons"])
        frames = served[i:i + n]
        i += n
        # the instants the ranges belong to: their bursts' arrivals (world_server.arrival_us)
        t_mid = float(np.mean([f[0] if f[2] is None else arrival_us(
            path, world.position(f[2]), f[0] + world.params["latency_us"], world.sound_mps)
            for f in frames])) if frames else 0.0
        if t_mid > path.duration_s * 1e6:
            break
        slips.append(sum(abs(b["distance_mm"] - world.true_distance_mm(emitter, xyz))
                         > HALF_PERIOD_MM
                         for b, (_t, _p, emitter, xyz, _f) in zip(r["beacons"], frames)
                         if b["distance_mm"] is not None and emitter is not None))
        withheld.append(sum(b["reason"] == "ambiguous" for b in r["beacons"]))
        rows.append((r, kf.get(r["seq"]), t_mid))
    lsq_settle = next((k for k, (r, _, _) in enumerate(rows) if r["valid"] and r["settled"]),
                      len(rows))
    kf_settle = next((k for k, (r, q, _) in enumerate(rows)
                      if q and q["state"] == 1 and r["settled"]), len(rows))
    start = max(lsq_settle, kf_settle)
    lsq_err, kf_err, t_fix, xyz_fix, truth_fix = [], [], [], [], []
    for r, q, t_mid in rows[start:]:
        truth = np.array(path.position(t_mid))
        t_fix.append(t_mid * 1e-6)
        truth_fix.append(truth)
        if r["valid"]:
            p = np.array([r["x_mm"], r["y_mm"], r["z_mm"]])
            lsq_err.append(p - truth)
            xyz_fix.append(p)
        else:
            xyz_fix.append(np.full(3, np.nan))
        if q and q["running"]:
            kf_err.append(np.array([q["x_mm"], q["y_mm"], q["z_mm"]])
                          - np.array(path.position(q["epoch_us"])))
    pk = kf_on_fixes(np.array(t_fix), np.array(xyz_fix).reshape(-1, 3))
    pk_err = [p - t for p, t in zip(pk, truth_fix) if np.all(np.isfinite(p))]
    span = (fix[-1]["t_ms"] - fix[0]["t_ms"]) / 1e3 if len(fix) > 1 else 0.0
    out = {"fixes": len(fix), "fix_hz": round((len(fix) - 1) / span, 2) if span else None,
           "period_slips": int(sum(slips[start:])), "lsq_period_slips": int(sum(slips[start:])),
           "settling_period_slips": int(sum(slips[:start])),
           "ambiguous_ranges": int(sum(withheld[start:])),
           "lsq_invalid_fixes": int(sum(not r["valid"] for r, _, _ in rows[start:])),
           "gated_ranges": int(sum(q["gated"] for _, q, _ in rows if q)), "lsq_gated_ranges": 0,
           "settling_fixes": kf_settle, "lsq_settling_fixes": lsq_settle,
           "kf_restarts": int(sum(1 for _, q, _ in rows if q and q["state"] == 2))}
    out.update(_figures(kf_err))
    out.update(_figures(lsq_err, "lsq_"))
    out.update(_figures(pk_err, "pkf_"))
    return out
