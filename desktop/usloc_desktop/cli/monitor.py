"""`usloc monitor`: read a tag's records (validated), log them (JSONL or CSV, flushed per
record), plot the track where a display exists, reconnect after unplug or reset. With no --port
it starts a virtual board with its world, deploys the tag to it and monitors that."""
HELP = "read, validate, log and plot a tag's records (no --port: on a fresh virtual board)"


def add_arguments(p):
    p.add_argument("--port", help="the tag's serial port (default: start a virtual board and deploy to it)")
    p.add_argument("--site", help="site file: the beacon map for the plot, and the virtual board's world")
    p.add_argument("--log", default="usloc-log.jsonl", help="log file, .jsonl or .csv (default usloc-log.jsonl)")
    p.add_argument("--count", type=int, help="stop after this many fixes")
    p.add_argument("--seconds", type=float, help="stop after this long")
    p.add_argument("--no-plot", action="store_true", help="no live plot even where a display exists")
    p.add_argument("--quiet", action="store_true", help="do not print each fix on stdout")
    p.add_argument("--seed", type=int, default=0, help="virtual board: the world's seed")


def calibrated_site(site, seed, path):
    """Write the site with the twin's calibration (phase offset, range scale and offsets)."""
    import json

    from ..analysis import calibration, pipelines
    from ..twin.world import World

    pl = pipelines.usloc()
    cal = calibration.calibrate(World(site, seed=seed), site, pl, repeats=10)
    with open(path, "w") as f:
        json.dump(calibration.apply(site, cal, pl).to_dict(), f)


def run(args):
    import contextlib
    import os
    import sys

    from usloc import site as sitemod

    from ..board.monitor import Log, Monitor, Plot

    site = sitemod.load(args.site) if args.site else sitemod.preset("paper")
    plot = None
    if not args.no_plot and (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        plot = Plot(site)

    def show(rec):
        if plot:
            plot.add(rec)
        if rec["type"] == "fix" and not args.quiet:
            ranges = " ".join("%d:%s" % (b["id"], b["reason"] if b["distance_mm"] is None else "%.1f" % b["distance_mm"])
                              for b in rec["beacons"])
            print("fix %5d  t %9.3f s  x %8.1f  y %8.1f  z %8.1f mm  %-15s ranges %s" % (
                rec["seq"], rec["t_ms"] / 1e3, rec["x_mm"], rec["y_mm"], rec["z_mm"],
                ("ok" if rec["settled"] else "ok, settling") if rec["valid"] else rec["reason"], ranges),
                flush=True)
        if rec["type"] == "notice":
            print("tag %s: %s" % (rec["level"], rec["message"]), file=sys.stderr)

    # whatever ends the run (the count, Ctrl-C, a failed deploy): the summary, the log, the
    # board, its world server and its folder are closed, in reverse order of opening
    with contextlib.ExitStack() as stack:
        try:
            log = Log(args.log)
            stack.callback(log.close)
            port = args.port
            if port is None:
                port = _virtual_board(site, args.seed, stack)
            mon = Monitor(port, log, show)
            stack.callback(lambda: print(mon.summary(), file=sys.stderr))
            mon.run(args.count, args.seconds)
        except KeyboardInterrupt:
            pass
    return 0


def _virtual_board(site, seed, stack):
    """A virtual board with its world, the site calibrated in the twin and the tag deployed;
    stack closes them. Returns the board's port."""
    import os
    import sys
    import tempfile

    from ..board.deploy import deploy
    from ..board.vboard import launch

    tmp = stack.enter_context(tempfile.TemporaryDirectory(prefix="usloc-vboard-"))
    board, server = launch(site, os.path.join(tmp, "board"), seed=seed, keep_log=False)
    stack.callback(server.close)
    stack.callback(board.close)
    # as with a real installation: calibrate (usloc calibrate) before use, here in the twin
    cal_path = os.path.join(tmp, "site.json")
    calibrated_site(site, seed + 1, cal_path)
    print("monitor: virtual board at %s, site calibrated in the twin, deploying" % board.device, file=sys.stderr)
    deploy(board.device, cal_path, tag_options={"realtime": True},
           log=lambda m: print(m, file=sys.stderr))
    return board.device
