"""Coverage planning: which beacons reach each grid point of a site (the paper's Fig. 7), and the
paper's Fig. 1 layout of triangular beacon patterns over a whole room.

The side of the triangle: each beacon's beam reaches R = (ceiling - tag height) * tan(half-angle)
on the tag's plane; a triangle whose side is at most R lies wholly inside all three circles (its
farthest point from a vertex is another vertex). The paper: 2.72 m, 35 deg -> R = 1.905 m, so
"less than 2 m", and it chose 1.8 m."""
import math

import numpy as np
from usloc import coverage

from ..errors import InputError


MAX_CELLS = 1e6  # coverage samples of a room
MAX_BEACONS = 100000


class PlanError(InputError):
    """A room that cannot hold one triangle, or impossible heights."""


def grid_coverage(site):
    """[{"name", "x_mm", "y_mm", "beacons", "valid"}] for the site's grid on its plane."""
    z = site.plane_z_mm
    out = []
    for name, x, y in site.grid:
        ids = coverage.covering(site, (x, y, z))
        out.append({"name": name, "x_mm": x, "y_mm": y, "beacons": ids, "valid": len(ids) >= 3})
    return out


def reach_mm(ceiling_mm, tag_height_mm, half_angle_deg=35.0):
    drop = ceiling_mm - tag_height_mm
    if drop <= 0:
        raise PlanError("the tag (%g mm) must be below the ceiling (%g mm)"
                        % (tag_height_mm, ceiling_mm))
    return drop * math.tan(math.radians(half_angle_deg))


def room_layout(width_mm, length_mm, ceiling_mm, tag_height_mm, half_angle_deg=35.0, side_mm=None,
                cell_mm=50.0):
    """Beacons on a triangular lattice over the room: {"side_mm", "reach_mm", "beacons": [(x, y)],
    "count", "covered3_frac", "covered_frac"}; coverage is sampled on a cell_mm grid."""
    r = reach_mm(ceiling_mm, tag_height_mm, half_angle_deg)
    side = r if side_mm is None else side_mm
    if not side > 0:
        raise PlanError("side %g mm must be positive" % side)
    if side > r:
        raise PlanError("side %g mm exceeds the beam's reach %.0f mm" % (side, r))
    row = side * math.sqrt(3) / 2
    if width_mm < side or length_mm < row:
        raise PlanError("room %gx%g mm is too small for one triangle "
                        "(side %.0f mm, height %.0f mm)"
                        % (width_mm, length_mm, side, row))
    nrows = int(math.ceil(length_mm / row)) + 1
    ncols = int(math.ceil(width_mm / side)) + 1
    # centre the lattice on the room
    y0 = (length_mm - (nrows - 1) * row) / 2
    beacons = []
    for i in range(nrows):
        shift = side / 2 if i % 2 else 0.0
        x0 = (width_mm - (ncols - 1) * side) / 2 - shift
        for j in range(ncols + (1 if i % 2 else 0)):
            x = x0 + j * side
            if -side / 2 <= x <= width_mm + side / 2:
                beacons.append((x, y0 + i * row))
    if len(beacons) > MAX_BEACONS:
        raise PlanError("%d beacons (side %.0f mm): more than %d to plan"
                        % (len(beacons), side, MAX_BEACONS))
    cell_mm = max(cell_mm, math.sqrt(width_mm * length_mm / MAX_CELLS))  # big rooms: coarser cells
    xs = np.arange(cell_mm / 2, width_mm, cell_mm)
    ys = np.arange(cell_mm / 2, length_mm, cell_mm)
    n = np.zeros((len(ys), len(xs)), dtype=np.int32)
    for bx, by in beacons:  # each beacon counts on the cells within its reach only
        i0, i1 = np.searchsorted(ys, [by - r, by + r])
        j0, j1 = np.searchsorted(xs, [bx - r, bx + r])
        d2 = (xs[None, j0:j1] - bx) ** 2 + (ys[i0:i1, None] - by) ** 2
        n[i0:i1, j0:j1] += d2 <= r * r
    return {"side_mm": side, "reach_mm": r, "beacons": beacons, "count": len(beacons),
            "covered3_frac": float(np.mean(n >= 3)), "covered_frac": float(np.mean(n >= 1))}
