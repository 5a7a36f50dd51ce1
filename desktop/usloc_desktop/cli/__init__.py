"""The `usloc` command line. Each subcommand lives in its own module `usloc_desktop.cli.<name>`
with HELP, add_arguments(parser) and run(args) -> exit code; modules import heavy packages inside
run() so that `usloc --help` stays fast. Bad input raises UsageError (or one of BAD_INPUT: the
library's errors for a bad site file, a world it cannot render, too few captures to calibrate):
one line on stderr and exit code 2. Numeric arguments go through finite()."""
import argparse
import importlib
import sys

from .options import UsageError

# Order is the order of `usloc --help`.
COMMANDS = ("bench", "campaign", "calibrate", "plan", "report", "demo", "vboard", "deploy", "monitor")


# Library errors that mean bad input (a site file the twin cannot render, captures too few to
# calibrate on): (module, class), looked up only once raised, so `usloc --help` imports nothing.
BAD_INPUT = (("usloc.site", "SiteError"), ("usloc_desktop.twin.world", "WorldError"),
             ("usloc_desktop.analysis.calibration", "CalibrationError"),
             ("usloc_desktop.analysis.planner", "PlanError"))


def bad_input(e):
    """True when exception e is the user's bad input (UsageError or one of BAD_INPUT)."""
    if isinstance(e, UsageError):
        return True
    for mod, name in BAD_INPUT:
        cls = getattr(sys.modules.get(mod), name, None)
        if cls is not None and isinstance(e, cls):
            return True
    return False


def build_parser():
    parser = argparse.ArgumentParser(prog="usloc", description="usloc: ultrasonic indoor localization for mobile robots")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        mod = importlib.import_module("usloc_desktop.cli." + name)
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        return 130
    except Exception as e:
        if not bad_input(e):
            raise
        print("usloc %s: error: %s" % (args.command, str(e).replace("\n", " ")), file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
