"""Sound paths from a ceiling beacon to tags: the direct ray, the floor's specular reflection
and first-order reflections from the faces of box obstacles (shelves), each checked for
obstruction by the boxes. Image-source method, vectorised over M tags.

Coordinates are the site's: mm, z positive downward (the beacon points along +z, the tag's
receiver along -z). Higher-order reflections (floor-ceiling-floor, ...) arrive after the frame
ends or tens of dB down, and are left out."""
import numpy as np

_EPS_MM = 1e-3  # boxes shrink by this for blocking tests, so a ray touching a face is not blocked


class Box:
    """An axis-aligned box (shelf, cabinet) between corners lo and hi, mm, site coordinates."""

    def __init__(self, x0, y0, z0, x1, y1, z1):
        a = np.array([x0, y0, z0], dtype=float)
        b = np.array([x1, y1, z1], dtype=float)
        self.lo = np.minimum(a, b)
        self.hi = np.maximum(a, b)
        if np.any(self.hi - self.lo <= 2 * _EPS_MM):
            raise ValueError("box %r has no volume" % ((x0, y0, z0, x1, y1, z1),))

    def faces(self):
        """(axis, plane coordinate, outward sign) of the six faces."""
        return [(a, c, s) for a in range(3) for c, s in ((self.lo[a], -1.0), (self.hi[a], 1.0))]


def shelf(x0, y0, x1, y1, height_mm, floor_z_mm):
    """A box standing on the floor, height_mm tall."""
    return Box(x0, y0, floor_z_mm - height_mm, x1, y1, floor_z_mm)


def blocked(a, b, boxes):
    """(M,) bool: the segments a[i] -> b[i] pass through a box's interior."""
    hit = np.zeros(len(a), dtype=bool)
    d = b - a
    with np.errstate(divide="ignore", invalid="ignore"):
        for box in boxes:
            lo = box.lo + _EPS_MM
            hi = box.hi - _EPS_MM
            t1 = (lo - a) / d
            t2 = (hi - a) / d
            inside = (a > lo) & (a < hi)  # where d == 0: the slab holds the whole line or none
            tmin = np.where(d == 0, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
            tmax = np.where(d == 0, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
            enter = np.maximum(np.max(tmin, axis=1), 0.0)
            leave = np.minimum(np.min(tmax, axis=1), 1.0)
            hit |= enter < leave
    return hit


def _cosines(src, via, tags):
    """cos of the emitter angle (ray leaving src towards via, against +z) and of the receiver
    angle (ray arriving at the tag from via, against -z)."""
    out = via - src
    arr = via - tags
    cos_e = out[:, 2] / np.linalg.norm(out, axis=1)
    cos_r = -arr[:, 2] / np.linalg.norm(arr, axis=1)
    return cos_e, cos_r


class PathSet:
    """M tags x P candidate paths: length_mm, cos_e, cos_r, gain (reflection loss and blocking
    combined; 0 where the path does not exist) and kind ("direct", "floor", "box<i>:<face>")."""

    def __init__(self, n_tags):
        self.length_mm, self.cos_e, self.cos_r, self.gain, self.kind = [], [], [], [], []
        self.n = n_tags

    def add(self, kind, length, cos_e, cos_r, gain):
        self.kind.append(kind)
        for name, v in (("length_mm", length), ("cos_e", cos_e), ("cos_r", cos_r), ("gain", gain)):
            getattr(self, name).append(np.broadcast_to(np.asarray(v, dtype=float), (self.n,)))

    def arrays(self):
        """(length_mm, cos_e, cos_r, gain) as (M, P) arrays."""
        return tuple(np.stack(getattr(self, k), axis=1)
                     for k in ("length_mm", "cos_e", "cos_r", "gain"))


def trace(beacon, tags, floor_z_mm=None, floor_gain=0.9, boxes=(), box_gain=0.7, block_gain=0.01):
    """All candidate paths from one beacon (3,) to M tags (M, 3)."""
    tags = np.atleast_2d(np.asarray(tags, dtype=float))
    m = len(tags)
    src = np.broadcast_to(np.asarray(beacon, dtype=float), (m, 3))
    ps = PathSet(m)

    length = np.linalg.norm(tags - src, axis=1)
    ce, cr = _cosines(src, tags, tags + (tags - src))  # via beyond the tag: same direction
    ps.add("direct", length, ce, cr, np.where(blocked(src, tags, boxes), block_gain, 1.0))

    mirrors = []
    if floor_z_mm is not None:
        mirrors.append(("floor", 2, float(floor_z_mm), 1.0, None, floor_gain))
    for i, box in enumerate(boxes):
        for a, c, s in box.faces():
            mirrors.append(("box%d:%s%s" % (i, "-+"[s > 0], "xyz"[a]), a, c, s, box, box_gain))
    for kind, a, c, s, box, refl in mirrors:
        # both ends on the outer side of the plane (the floor: above it, i.e. smaller z)
        side = (-1.0 if box is None else s)
        ok = (side * (src[:, a] - c) > 0) & (side * (tags[:, a] - c) > 0)
        image = src.copy()
        image[:, a] = 2 * c - src[:, a]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (c - image[:, a]) / (tags[:, a] - image[:, a])
        via = image + (tags - image) * t[:, None]
        if box is not None:
            for o in range(3):
                if o != a:
                    ok &= (via[:, o] >= box.lo[o]) & (via[:, o] <= box.hi[o])
        via = np.where(ok[:, None], via, tags + (tags - src))  # placeholder geometry where absent
        ce, cr = _cosines(src, via, tags)
        g = np.where(ok, refl, 0.0)
        g = g * np.where(blocked(src, via, boxes) | blocked(via, tags, boxes), block_gain, 1.0)
        ps.add(kind, np.linalg.norm(tags - image, axis=1), ce, cr, g)
    return ps
