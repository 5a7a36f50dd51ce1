"""`usloc deploy`: compile the tag app with mpy-cross for the board's architecture and copy it
with mpremote (lib/usloc/*.mpy, lib/*.mpy, main.py, site.json, tag.json), then start it; a
board whose firmware has the app frozen gets site.json and tag.json only."""
HELP = "compile (mpy-cross) and copy (mpremote) the tag application to a board, then start it"


def add_arguments(p):
    from . import options

    board = p.add_argument_group("board")
    board.add_argument("--port", required=True,
                       help="the board's serial port (or a vboard's device)")
    board.add_argument("--march", help="mpy-cross architecture (default: asked of the board, "
                       "e.g. armv7emsp, x64)")
    board.add_argument("--no-start", action="store_true",
                       help="copy only; do not soft-reset into main.py")
    options.add_argument(p.add_argument_group("site"), "the site the tag uses (site.json)")
    tag = p.add_argument_group("tag options (tag.json)")
    tag.add_argument("--output", choices=("text", "marvelmind", "both"), default="text",
                     help="record format the tag sends (default text)")
    tag.add_argument("--realtime", action="store_true",
                     help="virtual board: pace fixes to the wall clock")


def run(args):
    from . import options
    from ..board.deploy import deploy

    deploy(args.port, options.resolve(args.site), args.march,
           {"output": args.output, "realtime": args.realtime}, start=not args.no_start)
    return 0
