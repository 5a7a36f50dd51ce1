"""`usloc vboard`: a virtual tag board (MicroPython unix port on a pseudo-terminal; or, with
--board m4, the tag firmware on an emulated Cortex-M4F under QEMU) and the world it measures;
prints the port to give mpremote, `usloc deploy` or `usloc monitor`."""
HELP = "start a virtual tag board on a pseudo-terminal, with the twin's world server"

SPEED_MAX_M_S = 5.0


def add_arguments(p):
    from . import options

    p.add_argument("--dir", default="vboard",
                   help="the board's filesystem folder (default ./vboard)")
    options.add_argument(p, "the world the board measures")
    p.add_argument("--seed", type=int, default=0, help="seed of the world's noise")
    p.add_argument("--speed", type=float, default=0.5,
                   help="robot speed along its circle, m/s (default 0.5)")
    p.add_argument("--place-file", metavar="FILE",
                   help="the tag stands still where FILE says (\"x y z\" mm; read again when it "
                   "changes: usloc calibrate --place-file writes it) instead of driving a circle")
    p.add_argument("--silent", default="", help="comma-separated beacon ids that never answer")
    p.add_argument("--board", choices=("unix", "m4"), default="unix",
                   help="unix: the MicroPython unix port (default); m4: the tag firmware on an "
                   "emulated Cortex-M4F (qemu-system-arm mps2-an386, -icount shift=3: 125 MIPS; "
                   "built from MICROPY_DIR when needed)")


def parse_ids(text):
    from .options import UsageError

    try:
        return [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise UsageError("--silent: expected beacon ids like 2,5, got %r" % text)


def run(args):
    import signal
    import sys
    import time

    from . import options
    from ..board.vboard import launch
    from ..board.world_server import Trajectory

    options.finite(args.speed, "--speed", 0, SPEED_MAX_M_S, "m/s", lo_open=True)
    site = options.resolve(args.site)
    options.folder(args.dir, "--dir")
    path = Trajectory.around(site, speed_mm_s=args.speed * 1e3)
    if args.place_file:
        from ..board.placement import PlacementFile

        path = PlacementFile(args.place_file, path.position(0))

    def log(m):  # the board's events (restarts, a relay fault) on stderr
        print(m, file=sys.stderr, flush=True)

    if args.board == "m4":
        from ..board import m4board

        board, server = m4board.launch(site, args.seed, parse_ids(args.silent), path,
                                       keep_log=False, log=log)
        where = "emulated Cortex-M4F at %d MIPS" % m4board.MIPS
    else:
        board, server = launch(site, args.dir, args.seed, parse_ids(args.silent), path,
                               keep_log=False, log=log)  # runs for ever: no log of the frames
        where = "folder %s" % board.fs_dir
    # `kill` too ends the interpreter it started (the finally below)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    print(board.device, flush=True)
    print("vboard: %s, world at %s; Ctrl-C ends it" % (where, server.address), flush=True)
    try:
        while True:
            time.sleep(1)
    finally:
        board.close()
        server.close()
