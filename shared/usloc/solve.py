"""Position from ranges: the paper's closed form (eq. 3-5), its three-frame average (eq. 6-23,
derived from the beacon coordinates) and least-squares multilateration (Gauss-Newton).

Board-safe and single-precision-safe (the STM32 port computes in float32): everything runs in
metres about the beacons' centroid, and squared ranges enter only as differences written as
products, (a - b)(a + b), never as the difference of two large squares.

The paper prints the frames of eq. (9)-(14) with rounded constants (1750, 925, 1540, 825) and the
transforms (18)-(23) with the wrong signs: frame 2's origin is beacon 2 at x = +1800 mm, not
-1800, and frame 3 is turned by -120.969 deg about beacon 3 at (+900, +1500), not +120.969 about
(-900, -1500). Used as printed they put C1 metres away (tests/test_solve.py shows it). Here each
frame is built from the coordinates: origin beacon i, x towards beacon j, y towards beacon k."""
import math

METHODS = ("lsq", "closed", "three_frame")
REASONS = ("ok", "count", "bad_range", "degenerate", "no_intersection", "inconsistent",
           "no_convergence")

# Replaceable square root: tests/test_solve_float32.py puts a float32 one here to run the solver
# as the board's single-precision FPU would.
sqrt = math.sqrt

STEP_TOL_M = 1e-5  # Gauss-Newton stops when a step is under 10 um (float32 noise is ~0.3 um)
DEGENERATE_RATIO = 1e-6  # a normal matrix whose determinant is under this fraction of trace^dim
MAX_RANGE_MM = 1e6  # 1 km: beyond any ultrasonic range, and keeps squares far from overflow


class Fix:
    """A position (mm) with how much to trust it. ok False: x, y, z are 0.0 and reason says why."""

    def __init__(self, method):
        self.method = method
        self.x = self.y = self.z = 0.0
        self.ok = False
        self.reason = "count"
        self.residual_mm = 0.0  # RMS of the range residuals
        self.residuals_mm = []
        self.gdop = 0.0  # sqrt(trace((J^T J)^-1)): mm of position per mm of range noise
        self.n = 0  # beacons used
        self.iterations = 0

    def xyz(self):
        return (self.x, self.y, self.z)

    def __repr__(self):
        return "Fix(%s x=%.2f y=%.2f z=%.2f mm, %s, residual %.3f mm, gdop %.2f)" % (
            self.method, self.x, self.y, self.z, self.reason, self.residual_mm, self.gdop)


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _norm(a):
    return sqrt(_dot(a, a))


def _unit(a):
    n = _norm(a)
    return (a[0] / n, a[1] / n, a[2] / n) if n > 0 else (0.0, 0.0, 0.0)


_INF = float("inf")
_NINF = -_INF


def _finite(v):
    return v == v and v != _INF and v != _NINF


def beacon_frame(o, bj, bk, side):
    """Orthonormal frame at o: ex towards bj, ey towards bk in the plane, ez = ex x ey turned to
    the tag's side (+z global when side > 0). None when the three points are (nearly) collinear."""
    ex = _unit(_sub(bj, o))
    v = _sub(bk, o)
    t = _dot(v, ex)
    w = (v[0] - t * ex[0], v[1] - t * ex[1], v[2] - t * ex[2])
    if _norm(w) < 1e-3 * _norm(v):
        return None
    ey = _unit(w)
    ez = _cross(ex, ey)
    if ez[2] * side < 0:
        ez = (-ez[0], -ez[1], -ez[2])
    return ex, ey, ez


def _trilaterate(b, d, i, j, k, side):
    """Paper eq. (3)-(5) in the frame of beacons i (origin), j (x axis), k (xy plane); the point
    in the centred metre coordinates, or a reason string."""
    f = beacon_frame(b[i], b[j], b[k], side)
    if f is None:
        return "degenerate"
    ex, ey, ez = f
    x2 = _dot(_sub(b[j], b[i]), ex)
    vk = _sub(b[k], b[i])
    x3 = _dot(vk, ex)
    y3 = _dot(vk, ey)
    di, dj, dk = d[i], d[j], d[k]
    # eq. (3) and (4), squares taken as differences of products
    x = ((di - dj) * (di + dj) + x2 * x2) / (2 * x2)
    y = ((di - dk) * (di + dk) + x3 * x3 + y3 * y3 - 2 * x * x3) / (2 * y3)
    rho = sqrt(x * x + y * y)
    z2 = (di - rho) * (di + rho)  # eq. (5)
    if z2 < 0:
        return "no_intersection"
    z = sqrt(z2)
    o = b[i]
    return (o[0] + x * ex[0] + y * ey[0] + z * ez[0], o[1] + x * ex[1] + y * ey[1] + z * ez[1],
            o[2] + x * ex[2] + y * ey[2] + z * ez[2])


def _inverse(a):
    """The inverse of a symmetric 2x2 or 3x3 A (lists of rows), or None if singular."""
    if len(a) == 2:
        det = a[0][0] * a[1][1] - a[0][1] * a[1][0]
        if abs(det) <= DEGENERATE_RATIO * (a[0][0] + a[1][1]) ** 2:
            return None
        return ((a[1][1] / det, -a[0][1] / det), (-a[1][0] / det, a[0][0] / det))
    c00 = a[1][1] * a[2][2] - a[1][2] * a[2][1]
    c01 = a[1][2] * a[2][0] - a[1][0] * a[2][2]
    c02 = a[1][0] * a[2][1] - a[1][1] * a[2][0]
    det = a[0][0] * c00 + a[0][1] * c01 + a[0][2] * c02
    if abs(det) <= DEGENERATE_RATIO * (a[0][0] + a[1][1] + a[2][2]) ** 3:
        return None
    c11 = (a[0][0] * a[2][2] - a[0][2] * a[2][0]) / det
    c12 = (a[0][1] * a[2][0] - a[0][0] * a[2][1]) / det
    c22 = (a[0][0] * a[1][1] - a[0][1] * a[1][0]) / det
    c01 /= det
    c02 /= det
    return ((c00 / det, c01, c02), (c01, c11, c12), (c02, c12, c22))


def _solve_sym(a, g):
    """x with A x = g for a symmetric 2x2 or 3x3 A, or None if singular."""
    inv = _inverse(a)
    if inv is None:
        return None
    n = len(g)
    out = [0.0] * n
    for r in range(n):
        row = inv[r]
        acc = 0.0
        for c in range(n):
            acc += row[c] * g[c]
        out[r] = acc
    return out


def _normal(b, p, dim):
    """J^T J and the unit vectors to p (rows of J) for the first dim coordinates."""
    rows = [_unit(_sub(p, bi)) for bi in b]
    a = [[0.0] * dim for _ in range(dim)]
    # accumulated in place: a sum() over a generator per entry would add a generator object
    # per entry to the float products' own allocations (each float is a heap object on the
    # board; this solver allocates per fix, unlike the detector)
    for r in rows:
        for c in range(dim):
            ac = a[c]
            rc = r[c]
            for e in range(dim):
                ac[e] += rc * r[e]
    return a, rows


def _start(b, d, side):
    """Linearised start: the least-squares point of the differenced sphere equations in the
    beacons' plane, then the out-of-plane offset from the mean of d^2 - (in-plane distance)^2.
    Returns the point or a reason."""
    n = len(b)
    far = 0
    for i in range(1, n):
        if _norm(_sub(b[i], b[0])) > _norm(_sub(b[far], b[0])):
            far = i
    off = -1.0
    k = 0
    ex = _unit(_sub(b[far], b[0]))
    for i in range(n):  # the beacon furthest off the line b0-far spans the plane
        v = _sub(b[i], b[0])
        t = _dot(v, ex)
        o = _norm((v[0] - t * ex[0], v[1] - t * ex[1], v[2] - t * ex[2]))
        if o > off:
            off, k = o, i
    f = beacon_frame(b[0], b[far], b[k], side)
    if f is None:
        return "degenerate"
    ex, ey, ez = f
    # beacons are centred (sum b = 0): p.b_i = (|b_i|^2 - mean|b|^2 - (d_i^2 - mean d^2)) / 2
    bb = [_dot(bi, bi) for bi in b]
    g = []
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += (d[i] - d[j]) * (d[i] + d[j]) - (bb[i] - bb[j])
        g.append(-s / (2 * n))
    uv = [(_dot(bi, ex), _dot(bi, ey)) for bi in b]
    a = [[sum(q[0] * q[0] for q in uv), sum(q[0] * q[1] for q in uv)],
         [sum(q[0] * q[1] for q in uv), sum(q[1] * q[1] for q in uv)]]
    gu = sum(uv[i][0] * g[i] for i in range(n))
    gv = sum(uv[i][1] * g[i] for i in range(n))
    sol = _solve_sym(a, [gu, gv])
    if sol is None:
        return "degenerate"
    u, v = sol
    w2 = 0.0
    for i in range(n):  # beacons off the plane only shift the start; Gauss-Newton corrects it
        du = u - uv[i][0]
        dv = v - uv[i][1]
        rho = sqrt(du * du + dv * dv)
        w2 += (d[i] - rho) * (d[i] + rho)
    w2 = w2 / n
    w = sqrt(w2) if w2 > 0 else 0.0
    return (u * ex[0] + v * ey[0] + w * ez[0], u * ex[1] + v * ey[1] + w * ez[1],
            u * ex[2] + v * ey[2] + w * ez[2]), w2


def _gauss_newton(b, d, p, dim, max_iter):
    """Refine p (a list; dim 2 keeps z fixed). Returns (p, iterations) or a reason."""
    for it in range(1, max_iter + 1):
        a, rows = _normal(b, p, dim)
        g = [0.0] * dim
        for i in range(len(b)):
            r = _norm(_sub(p, b[i])) - d[i]
            for c in range(dim):
                g[c] -= rows[i][c] * r
        step = _solve_sym(a, g)
        if step is None:
            return "degenerate"
        for c in range(dim):
            p[c] += step[c]
        if sqrt(sum(s * s for s in step)) < STEP_TOL_M:
            return p, it
    return "no_convergence"


def _fail(fix, reason):
    fix.x = fix.y = fix.z = fix.residual_mm = fix.gdop = 0.0
    fix.residuals_mm = []
    fix.ok = False
    fix.reason = reason
    return fix


def locate(beacons, distances_mm, method="lsq", height_mm=None, side=1, max_residual_mm=50.0,
           max_iter=20):
    """Tag position from beacon positions [(x, y, z) mm] and ranges [mm]. method: "lsq" (3 or
    more beacons anywhere in 3-D; height_mm fixes z for a 2.5-D solve), "closed" (paper eq. 3-5
    on the first three beacons), "three_frame" (paper eq. 6-23: the mean of the three frames).
    side: the tag lies on the +z (side > 0) or -z side of the beacons' plane. Bad ranges or
    geometry never raise: the Fix has ok False and a reason."""
    if method not in METHODS:
        raise ValueError("method: one of " + ", ".join(METHODS))
    if height_mm is not None and method != "lsq":
        raise ValueError("height_mm needs method 'lsq'")
    fix = Fix(method)
    n = len(beacons)
    fix.n = n
    reason = _bad_input(beacons, distances_mm, height_mm)
    if reason is not None:
        return _fail(fix, reason)
    # centred metres: keeps float32 sums of squares small and well-conditioned
    c = [sum(bi[e] for bi in beacons) / n for e in range(3)]
    b = [((bi[0] - c[0]) * 1e-3, (bi[1] - c[1]) * 1e-3, (bi[2] - c[2]) * 1e-3) for bi in beacons]
    d = [di * 1e-3 for di in distances_mm]
    tol = max_residual_mm * 1e-3
    reason = _apart(b, d, tol)
    if reason is not None:
        return _fail(fix, reason)
    if method == "lsq":
        p = _lsq(fix, b, d, c, side, height_mm, tol, max_iter)
    else:
        p = _frames(b, d, method, side)
    if isinstance(p, str):
        return _fail(fix, p)
    return _finish(fix, b, d, c, p, 3 if height_mm is None else 2, max_residual_mm)


def _bad_input(beacons, distances_mm, height_mm):
    """Why these inputs give no fix ("count", "bad_range", "degenerate"), or None."""
    n = len(beacons)
    if n < 3 or n != len(distances_mm):
        return "count"
    for di in distances_mm:
        if not _finite(di) or not 0 < di < MAX_RANGE_MM:
            return "bad_range"
    for bi in beacons:
        if len(bi) != 3 or max(abs(bi[0]), abs(bi[1]), abs(bi[2])) >= MAX_RANGE_MM or not (
                _finite(bi[0]) and _finite(bi[1]) and _finite(bi[2])):
            return "degenerate"
    if height_mm is not None and not _finite(height_mm):
        return "bad_range"
    return None


def _apart(b, d, tol):
    """"degenerate" when two beacons coincide, "no_intersection" when two spheres miss each
    other by more than tol (|d_i - d_j| <= |b_i - b_j| <= d_i + d_j within tol), else None."""
    n = len(b)
    for i in range(n):
        for j in range(i + 1, n):
            bij = _norm(_sub(b[i], b[j]))
            if bij == 0:
                return "degenerate"
            if abs(d[i] - d[j]) > bij + tol or d[i] + d[j] < bij - tol:
                return "no_intersection"
    return None


def _lsq(fix, b, d, c, side, height_mm, tol, max_iter):
    """Gauss-Newton from the linearised start, z fixed at height_mm (mm) when given: the point
    (a list, centred metres) or a reason; sets fix.iterations."""
    start = _start(b, d, side)
    if isinstance(start, str):
        return start
    p, w2 = start
    p = list(p)
    dim = 3
    if height_mm is not None:
        p[2] = (height_mm - c[2]) * 1e-3
        dim = 2
    elif w2 < -tol * tol:
        return "no_intersection"
    res = _gauss_newton(b, d, p, dim, max_iter)
    if isinstance(res, str):
        return res
    p, fix.iterations = res
    return p


def _frames(b, d, method, side):
    """Paper eq. (3)-(5) in one frame ("closed") or the mean over the three ("three_frame"):
    the point (a list, centred metres) or a reason."""
    order = ((0, 1, 2),) if method == "closed" else ((0, 1, 2), (1, 2, 0), (2, 0, 1))
    pts = []
    for i, j, k in order:
        q = _trilaterate(b, d, i, j, k, side)
        if isinstance(q, str):
            return q
        pts.append(q)
    return [sum(q[e] for q in pts) / len(pts) for e in range(3)]


def _finish(fix, b, d, c, p, dim, max_residual_mm):
    """fix from the point p (centred metres): gdop, residuals, mm coordinates, ok or why not."""
    n = len(b)
    inv = _inverse(_normal(b, p, dim)[0])
    if inv is None:
        return _fail(fix, "degenerate")
    fix.gdop = sqrt(max(inv[0][0] + inv[1][1] + (inv[2][2] if dim == 3 else 0.0), 0.0))
    fix.residuals_mm = [(_norm(_sub(p, b[i])) - d[i]) * 1e3 for i in range(n)]
    fix.residual_mm = sqrt(sum(r * r for r in fix.residuals_mm) / n)
    fix.x = p[0] * 1e3 + c[0]
    fix.y = p[1] * 1e3 + c[1]
    fix.z = p[2] * 1e3 + c[2]
    if not (_finite(fix.x) and _finite(fix.y) and _finite(fix.z) and _finite(fix.residual_mm)):
        return _fail(fix, "no_convergence")
    if fix.residual_mm > max_residual_mm:
        return _fail(fix, "inconsistent")
    fix.ok = True
    fix.reason = "ok"
    return fix
