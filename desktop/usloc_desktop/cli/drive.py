"""`usloc drive`: a robot follows a trajectory in the twin with the real tag application on the
virtual board; its range filter's fixes and its least-squares fixes against the world's truth."""
HELP = "drive a robot through the twin with the tag app on a virtual board; fixes vs truth"

SPEED_MAX_M_S = 5.0
FLOOR_MAX_MM = 50.0  # --floor-mm: a floor, not a ramp
# board.drive.PATHS (tests/test_drive.py checks): named here so `usloc --help` needs no numpy
PATHS = ("line", "ellipse", "circle", "square", "stop-and-go")


def add_arguments(p):
    from . import options

    options.add_argument(p, "the world the robot drives through")
    p.add_argument("--path", default="ellipse",
                   help="built-in path: %s (default ellipse)" % ", ".join(PATHS))
    p.add_argument("--trajectory", help="CSV of t_s,x_mm,y_mm rows (a header line; linear "
                   "between rows; the run lasts the file); overrides --path")
    p.add_argument("--speed", type=float, default=0.5, help="m/s along a built-in path "
                   "(default 0.5; 0: standing at the centroid)")
    p.add_argument("--seconds", type=float, default=20.0,
                   help="duration of a built-in path, s (default 20)")
    p.add_argument("--seed", type=int, default=0, help="seed of the world's noise")
    p.add_argument("--floor-mm", type=float, default=0.0, help="the floor under the robot "
                   "uneven by up to +-this, mm, one wave a metre along x and y (the tag rides it; "
                   "default 0: flat)")
    p.add_argument("--range-epoch", choices=("arrival", "trigger"), default="arrival",
                   help="the instant the tag gives each range: arrival (trigger + flight, when "
                   "the twin's burst reaches the moving robot; default) or trigger (8-9 ms "
                   "early: what that costs)")
    p.add_argument("--json", action="store_true", help="one JSON object of figures on stdout")


def run(args):
    import json
    import os
    import sys
    import tempfile

    from . import options
    from .monitor import calibrated_site
    from ..board import drive
    from ..twin.world import World

    options.finite(args.speed, "--speed", 0, SPEED_MAX_M_S, "m/s")
    options.finite(args.seconds, "--seconds", 1, 3600, "s")
    options.finite(args.floor_mm, "--floor-mm", 0, FLOOR_MAX_MM, "mm")
    if args.seed < 0:
        raise options.UsageError("--seed must be >= 0, got %d" % args.seed)
    site = options.resolve(args.site)
    if args.trajectory:
        path = drive.load_csv(args.trajectory, site, args.floor_mm)
    else:
        path = drive.builtin(args.path, site, args.speed * 1e3, args.seconds, args.floor_mm)
    with tempfile.TemporaryDirectory(prefix="usloc-drive-") as tmp:
        cal = os.path.join(tmp, "site.json")
        calibrated_site(site, args.seed + 1, cal)  # as usloc monitor: calibrated in the twin
        fix, kf, served = drive.drive(site, cal, path, args.seed, args.range_epoch)
    out = drive.evaluate(World(site, seed=args.seed), path, fix, kf, served)
    out.update({"path": "file" if args.trajectory else args.path,
                "speed_m_s": None if args.trajectory else args.speed, "seed": args.seed,
                "floor_mm": args.floor_mm,
                "range_epoch": args.range_epoch})
    if args.json:
        print(json.dumps(out, sort_keys=True))
    else:
        for k in sorted(out):
            print("%-22s %s" % (k, out[k]))
    sys.stdout.flush()
    return 0
