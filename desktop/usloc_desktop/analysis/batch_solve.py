"""usloc.solve.locate over many fixes at once, in numpy, for the twin's campaigns.

Not a second algorithm: the same centred-metre frame, linearised start and Gauss-Newton as
usloc.solve (methods "lsq" and "three_frame"), run on all rows together. Only rows on the common
path are answered here; any row that meets a check (a bad range, spheres that cannot meet, no
real root, slow convergence, a large residual) is handed to usloc.solve itself, so validity and
reasons are the core's by construction. tests/test_twin_batch_solve.py checks rows agree."""
import numpy as np
from usloc import solve


def _frames(b, side):
    """The core's frame (origin, ex, ey, ez) for beacon triples (i, j, k) of the centred b."""
    out = []
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        f = solve.beacon_frame(tuple(b[i]), tuple(b[j]), tuple(b[k]), side)
        out.append(None if f is None else (i, j, k, b[i]) + tuple(np.array(v) for v in f))
    return out


def locate(beacons, distances_mm, method="lsq", side=1, max_residual_mm=50.0, max_iter=20):
    """(xyz (M, 3) mm, ok (M,)) for rows of ranges (M, n) from the same beacons."""
    d_mm = np.asarray(distances_mm, dtype=float)
    m, n = d_mm.shape
    bm = np.asarray(beacons, dtype=float)
    c = bm.mean(axis=0)
    b = (bm - c) * 1e-3
    d = d_mm * 1e-3
    xyz = np.zeros((m, 3))
    ok = np.zeros(m, dtype=bool)
    fr = _frames(b, side) if n >= 3 else [None]
    easy = _plausible(b, d, max_residual_mm * 1e-3)
    if not _common_method(method, n, fr):
        easy[:] = False
    p = np.zeros((m, 3))
    if easy.any() and method == "three_frame":
        p, real = _three_frame(b, d, fr)
        easy &= real
    elif easy.any() and method == "lsq":
        rows = np.flatnonzero(easy)
        p[rows], conv = _lsq(b, d[rows], side, max_iter)
        easy[rows] = conv
    if easy.any():
        easy &= _acceptable(b, d, p, max_residual_mm)
        xyz[easy] = p[easy] * 1e3 + c
        ok[easy] = True
    for r in np.flatnonzero(~easy):  # everything off the common path: the core decides
        f = solve.locate([tuple(v) for v in bm], [float(v) for v in d_mm[r]], method=method,
                         side=side, max_residual_mm=max_residual_mm, max_iter=max_iter)
        if f.ok:
            xyz[r] = f.xyz()
            ok[r] = True
    return xyz, ok


def _plausible(b, d, tol):
    """(M,) rows the common path may answer: plausible ranges d (M, n) m, and every pair of
    spheres meeting within tol: |d_i - d_j| <= |b_i - b_j| + tol and
    d_i + d_j >= |b_i - b_j| - tol."""
    n = d.shape[1]
    easy = np.all(np.isfinite(d) & (d > 0) & (d < solve.MAX_RANGE_MM * 1e-3), axis=1)
    for i in range(n):
        for j in range(i + 1, n):
            bij = np.linalg.norm(b[i] - b[j])
            easy &= (np.abs(d[:, i] - d[:, j]) <= bij + tol) & (d[:, i] + d[:, j] >= bij - tol)
    return easy


def _common_method(method, n, fr):
    """Whether the common path solves `method` for n beacons with frames fr: lsq, or
    three_frame with exactly three beacons (the core's three frames use the first three)."""
    if method not in ("lsq", "three_frame") or n < 3 or any(f is None for f in fr):
        return False
    return not (method == "three_frame" and n != 3)


def _three_frame(b, d, fr):
    """The core's three-frame trilateration on every row: (the mean of the three frames'
    points (M, 3) m, (M,) whether each frame's z^2 >= 0: a real root). In a frame (o, ex, ey,
    ez) with beacon j at (x2, 0, 0) and k at (x3, y3, 0):
    x = (di^2 - dj^2 + x2^2) / 2 x2, y = (di^2 - dk^2 + x3^2 + y3^2 - 2 x x3) / 2 y3,
    z = sqrt(di^2 - x^2 - y^2)."""
    m = len(d)
    acc = np.zeros((m, 3))
    real = np.ones(m, dtype=bool)
    for i, j, k, o, ex, ey, ez in fr:
        x2 = (b[j] - o) @ ex
        x3 = (b[k] - o) @ ex
        y3 = (b[k] - o) @ ey
        di, dj, dk = d[:, i], d[:, j], d[:, k]
        x = ((di - dj) * (di + dj) + x2 * x2) / (2 * x2)
        y = ((di - dk) * (di + dk) + x3 * x3 + y3 * y3 - 2 * x * x3) / (2 * y3)
        rho = np.sqrt(x * x + y * y)
        z2 = (di - rho) * (di + rho)
        real &= z2 >= 0
        z = np.sqrt(np.maximum(z2, 0))
        acc += o + x[:, None] * ex + y[:, None] * ey + z[:, None] * ez
    return acc / 3, real


def _acceptable(b, d, p, max_residual_mm):
    """(M,) the fixes p (M, 3) m the core would pass: the normal matrix invertible there (the
    core's GDOP needs its inverse: a singular one, the tag in the beacons' plane or so far off
    that the directions coincide, is "degenerate") and the rms residual within max_residual_mm."""
    good = ~_degenerate(_normal(b, p))
    res = np.linalg.norm(p[:, None, :] - b[None], axis=2) - d
    rms = np.sqrt(np.mean(res ** 2, axis=1)) * 1e3
    return good & np.isfinite(rms) & (rms <= max_residual_mm)


def _normal(b, p):
    """J^T J (M, 3, 3) at the points p (M, 3), as solve._normal."""
    diff = p[:, None, :] - b[None]
    with np.errstate(invalid="ignore", divide="ignore"):
        jac = diff / np.linalg.norm(diff, axis=2)[:, :, None]
    return np.einsum("mni,mnj->mij", jac, jac)


def _degenerate(a):
    """Rows where solve's normal-matrix inverse gives None: |det| <= solve.DEGENERATE_RATIO *
    trace^3 (3x3), with the determinant by the same cofactors; non-finite rows count as
    degenerate."""
    c00 = a[:, 1, 1] * a[:, 2, 2] - a[:, 1, 2] * a[:, 2, 1]
    c01 = a[:, 1, 2] * a[:, 2, 0] - a[:, 1, 0] * a[:, 2, 2]
    c02 = a[:, 1, 0] * a[:, 2, 1] - a[:, 1, 1] * a[:, 2, 0]
    det = a[:, 0, 0] * c00 + a[:, 0, 1] * c01 + a[:, 0, 2] * c02
    tr = a[:, 0, 0] + a[:, 1, 1] + a[:, 2, 2]
    with np.errstate(invalid="ignore"):
        return ~(np.abs(det) > solve.DEGENERATE_RATIO * tr ** 3)


def _lsq(b, d, side, max_iter):
    """The core's _start and _gauss_newton (3-D) on every row; (p (M, 3) m, converged (M,))."""
    m, n = d.shape
    far = int(np.argmax(np.linalg.norm(b - b[0], axis=1)))
    ex0 = (b[far] - b[0]) / np.linalg.norm(b[far] - b[0])
    v = b - b[0]
    off = np.linalg.norm(v - np.outer(v @ ex0, ex0), axis=1)
    k = int(np.flatnonzero(off == off.max())[0])
    frame = solve.beacon_frame(tuple(b[0]), tuple(b[far]), tuple(b[k]), side)
    o, ex, ey, ez = (np.array(t) for t in ((b[0],) + frame))
    # g_i = -(sum_j (d_i^2 - d_j^2) - sum_j (|b_i|^2 - |b_j|^2)) / 2n
    dd = (d[:, :, None] - d[:, None, :]) * (d[:, :, None] + d[:, None, :])
    bb = np.sum(b * b, axis=1)
    g = -(np.sum(dd, axis=2) - np.sum(bb[:, None] - bb[None, :], axis=1)) / (2 * n)
    uv = np.column_stack([b @ ex, b @ ey])
    a2 = uv.T @ uv
    # the core's _start: degenerate
    if abs(np.linalg.det(a2)) <= solve.DEGENERATE_RATIO * np.trace(a2) ** 2:
        return np.zeros((m, 3)), np.zeros(m, dtype=bool)
    u, vv = np.linalg.solve(a2, (g @ uv).T)
    du = u[:, None] - uv[:, 0]
    dv = vv[:, None] - uv[:, 1]
    rho = np.sqrt(du * du + dv * dv)
    w2 = np.mean((d - rho) * (d + rho), axis=1)
    w = np.sqrt(np.maximum(w2, 0))
    p = u[:, None] * ex + vv[:, None] * ey + w[:, None] * ez
    conv = w2 >= 0  # a negative root: the core decides (no_intersection or a start in the plane)
    done = np.zeros(m, dtype=bool)
    for _ in range(max_iter):
        diff = p[:, None, :] - b[None]
        rng = np.linalg.norm(diff, axis=2)
        jac = diff / rng[:, :, None]
        r = rng - d
        a = np.einsum("mni,mnj->mij", jac, jac)
        conv &= ~_degenerate(a)  # the core's _solve_sym gives None: "degenerate", the core decides
        a[~conv] = np.eye(3)
        try:
            step = np.linalg.solve(a, -np.einsum("mni,mn->mi", jac, r)[:, :, None])[:, :, 0]
        except np.linalg.LinAlgError:  # a singular row (tag in the beacons' plane): the core's
            return p, np.zeros(m, dtype=bool)
        conv &= np.isfinite(step).all(axis=1)
        p = p + np.where(done[:, None] | ~conv[:, None], 0.0, step)
        done |= np.linalg.norm(step, axis=1) < solve.STEP_TOL_M
        if done.all():
            break
    return p, conv & done
