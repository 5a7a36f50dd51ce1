"""`usloc demo`: the main job in the twin: a robot driving through the paper's valid region."""
HELP = ("the twin in the paper's setup: a robot drives, the tag prints fixes at 13 Hz "
        "(live plot or PNG)")


def add_arguments(p):
    from . import options

    options.add_argument(p.add_argument_group("site"))
    world = p.add_argument_group("twin world")
    world.add_argument("--seed", type=int, default=0, help="world seed (default 0)")
    world.add_argument("--duration", type=float, default=20.0,
                       help="simulated seconds (default 20)")
    world.add_argument("--speed", type=float, default=0.3, help="robot speed, m/s (default 0.3)")
    out = p.add_argument_group("output")
    out.add_argument("--png", metavar="FILE", default="usloc-demo.png",
                     help="picture written when there is no display (default usloc-demo.png)")
    out.add_argument("--no-live", action="store_true",
                     help="no live window even if a display exists")
    out.add_argument("--realtime", action="store_true",
                     help="pace the fixes to the simulated clock")


def _live(args):
    """A live window (a display, not --no-live); else --png is written: checked now, not after
    the drive."""
    import os

    from . import options

    if os.environ.get("DISPLAY") and not args.no_live:
        return True
    options.writable(args.png, "--png")
    return False


def run(args):
    import sys
    import time

    import numpy as np

    from . import options
    from ..analysis import calibration, demo, pipelines
    from ..report import figures
    from .options import UsageError, finite, world_errors
    from ..twin.world import World

    finite(args.duration, "--duration", 0, 3600, "s", lo_open=True)
    finite(args.speed, "--speed", 0, 5, "m/s")
    site = options.resolve(args.site)
    world_errors(site, 0.0, 0.0, args.seed)
    if site.plane_z_mm is None:
        raise UsageError("site %r needs plane_z_mm for the demo" % site.name)
    live = _live(args)
    world = World(site, seed=args.seed)
    pl = pipelines.usloc()
    site = calibration.apply(site, calibration.calibrate(world, site, pl, repeats=5), pl)
    plt = figures.pyplot(interactive=live)
    fig, ax, truth_line, fix_pts = _figure(plt, site)
    if live:
        plt.ion()
        plt.show()
    truth, got, errs = [], [], []
    start = time.time()
    print("# t_s x_mm y_mm z_mm err_xy_mm ok")
    stats = {}
    path = demo.ellipse(site, args.speed * 1e3)  # mm/s
    for t, true, fix, ok in demo.fixes(world, site, pl, path, args.duration, stats):
        truth.append(true[:2])
        err = float(np.hypot(*(fix[:2] - true[:2]))) if ok else float("nan")
        if ok:
            got.append(fix[:2])
            errs.append(err)
        print("%7.3f %8.1f %8.1f %8.1f %6.1f %s" % (t, fix[0], fix[1], fix[2], err,
                                                    "ok" if ok else "invalid"))
        if live:
            truth_line.set_data(*np.array(truth).T)
            if got:
                fix_pts.set_data(*np.array(got).T)
            plt.pause(0.001)
        if args.realtime:
            time.sleep(max(0.0, t - (time.time() - start)))
    sys.stdout.flush()
    n = len(truth)
    _summary(n, args.duration, errs, site.capture["refine"], stats, start)
    truth_line.set_data(*np.array(truth).T)
    if got:
        fix_pts.set_data(*np.array(got).T)
    ax.set_title("usloc demo: %d fixes at %.1f Hz" % (n, n / args.duration))
    if not live:
        with options.replacing(args.png, "--png") as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches="tight")
        print("demo: wrote %s" % args.png, file=sys.stderr)
    return 0


def _figure(plt, site):
    """The map: the beacons, 500 mm of margin around them; returns (figure, axes, the truth's
    line, the fixes' points), the last two empty."""
    import numpy as np

    fig, ax = plt.subplots(figsize=(6, 5.5))
    b = np.array(site.positions())
    ax.plot(b[:, 0], b[:, 1], "^", color="C3", label="beacons")
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    truth_line, = ax.plot([], [], "-", color="grey", label="robot (truth)")
    fix_pts, = ax.plot([], [], ".", color="C0", label="fixes")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_xlim(b[:, 0].min() - 500, b[:, 0].max() + 500)
    ax.set_ylim(b[:, 1].min() - 500, b[:, 1].max() + 500)
    return fig, ax, truth_line, fix_pts


def _summary(n, duration_s, errs, refine, stats, start):
    """One line on stderr: fixes, rate, xy errors (mm) of the valid ones, the tracks' counts,
    wall time since start (time.time())."""
    import sys
    import time

    import numpy as np

    nan = float("nan")
    print("demo: %d fixes in %.1f s simulated (%.1f Hz), %d valid, xy error median %.1f mm, "
          "95 %% %.1f mm; refine %s, %d of %d ranges with the beacon's track locked, %d settled, "
          "%d a period off; %.1f s wall"
          % (n, duration_s, n / duration_s, len(errs), np.median(errs) if errs else nan,
             np.percentile(errs, 95) if errs else nan, refine, stats["locked"], stats["ranges"],
             stats["settled"], stats["off_period"], time.time() - start), file=sys.stderr)
