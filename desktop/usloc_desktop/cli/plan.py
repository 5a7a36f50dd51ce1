"""`usloc plan`: beam coverage of a site's grid (paper Fig. 7), or a room's beacon layout
(Fig. 1)."""
HELP = "coverage of a site's grid points, or a triangular beacon layout for a room (--room)"


def add_arguments(p):
    from . import options

    options.add_argument(p.add_argument_group("site"))
    room = p.add_argument_group("room layout")
    room.add_argument("--room", metavar="WxL",
                      help="room size in metres (e.g. 12x8): plan a layout")
    room.add_argument("--ceiling", type=float, default=3.0,
                      help="--room: ceiling height, m (default 3)")
    room.add_argument("--tag-height", type=float, default=0.28,
                      help="--room: tag height, m (default 0.28)")
    room.add_argument("--side", type=float,
                      help="--room: triangle side, m (default: the beam's reach)")
    out = p.add_argument_group("output")
    out.add_argument("--json", action="store_true", help="print JSON")
    out.add_argument("--png", metavar="FILE", default="usloc-plan.png",
                     help="--room: picture of the layout (default usloc-plan.png)")


ROOM_MAX_M = 100.0


def _room(spec):
    """(width, length) in mm from "WxL" in metres."""
    from .options import UsageError, finite

    try:
        width, length = (float(v) for v in spec.lower().split("x"))
    except ValueError:
        raise UsageError("--room: expected WxL in metres, e.g. 12x8, got %r" % spec)
    finite(width, "--room width", 0, ROOM_MAX_M, "m", lo_open=True)
    finite(length, "--room length", 0, ROOM_MAX_M, "m", lo_open=True)
    return width * 1e3, length * 1e3


def run(args):
    return _room_layout(args) if args.room else _grid(args)


def _room_layout(args):
    import json

    from . import options
    from ..analysis import planner
    from ..report import figures
    from .options import finite

    width, length = _room(args.room)
    finite(args.ceiling, "--ceiling", 0, 100, "m", lo_open=True)
    finite(args.tag_height, "--tag-height", 0, 100, "m")
    finite(args.side, "--side", 0.1, 100, "m")
    options.writable(args.png, "--png")
    site = options.resolve(args.site)
    plan = planner.room_layout(width, length, args.ceiling * 1e3, args.tag_height * 1e3,
                               site.beam_half_angle_deg,
                               None if args.side is None else args.side * 1e3)
    with options.replacing(args.png, "--png") as tmp:
        figures.room_plan(plan, width, length, tmp)
    if args.json:
        print(json.dumps(dict(plan, png=args.png), indent=1))
    else:
        print("side %.0f mm (beam reach %.0f mm), %d beacons, %.1f %% of the floor covered by 3+ "
              "beacons (%.1f %% by 1+); picture %s"
              % (plan["side_mm"], plan["reach_mm"], plan["count"], 100 * plan["covered3_frac"],
                 100 * plan["covered_frac"], args.png))
    return 0


def _grid(args):
    import json

    from . import options
    from ..analysis import planner
    from .options import UsageError

    site = options.resolve(args.site)
    if not site.grid or site.plane_z_mm is None:
        raise UsageError("site %r has no grid or plane_z_mm to plan" % site.name)
    pts = planner.grid_coverage(site)
    if args.json:
        print(json.dumps({"site": site.name, "plane_z_mm": site.plane_z_mm, "points": pts},
                         indent=1))
    else:
        for p in pts:
            print("%-4s %7.0f %7.0f  beacons %-10s %s"
                  % (p["name"], p["x_mm"], p["y_mm"], ",".join(map(str, p["beacons"])) or "-",
                     "valid" if p["valid"] else ""))
    return 0
