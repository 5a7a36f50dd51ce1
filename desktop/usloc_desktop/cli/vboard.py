"""`usloc vboard`: a virtual tag board (MicroPython unix port on a pseudo-terminal) and the
world it measures; prints the port to give mpremote, `usloc deploy` or `usloc monitor`."""
HELP = "start a virtual tag board on a pseudo-terminal, with the twin's world server"


def add_arguments(p):
    p.add_argument("--dir", default="vboard", help="the board's filesystem folder (default ./vboard)")
    p.add_argument("--site", help="site file of the world (default: the paper's setup)")
    p.add_argument("--seed", type=int, default=0, help="seed of the world's noise")
    p.add_argument("--speed", type=float, default=500.0, help="robot speed, mm/s (default 500)")
    p.add_argument("--silent", default="", help="comma-separated beacon ids that never answer")


def parse_ids(text):
    from .options import UsageError

    try:
        return [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise UsageError("--silent: expected beacon ids like 2,5, got %r" % text)


def run(args):
    import signal
    import time

    from usloc import site as sitemod

    from ..board.vboard import launch
    from ..board.world_server import Trajectory

    site = sitemod.load(args.site) if args.site else sitemod.preset("paper")
    board, server = launch(site, args.dir, args.seed, parse_ids(args.silent),
                           Trajectory.around(site, speed_mm_s=args.speed), keep_log=False)  # runs for ever
    signal.signal(signal.SIGTERM, lambda *_: exit(0))  # `kill` too ends the interpreter it started
    print(board.device, flush=True)
    print("vboard: folder %s, world at %s; Ctrl-C ends it" % (board.fs_dir, server.address), flush=True)
    try:
        while True:
            time.sleep(1)
    finally:
        board.close()
        server.close()
