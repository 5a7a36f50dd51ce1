"""Helpers every command shares: the --site option (a preset name or a site file), the usage
error and range checks of numeric arguments, and output files: checked before a long run and
written whole or not at all."""
import contextlib
import math
import os

from usloc import site as site_mod

from ..errors import InputError


class UsageError(InputError):
    """Bad input from the user: printed as one line, exit code 2."""


def resolve(spec):
    """The Site for a preset name or a site file path; usloc.site.SiteError (exit 2) when it is
    neither or the file cannot be used."""
    if os.path.exists(spec) or spec.endswith(".json") or os.sep in spec:
        return site_mod.load(spec)
    return site_mod.preset(spec)


def add_argument(p, use=""):
    """--site on parser or argument group p; `use` says what the command does with the site."""
    p.add_argument("--site", default="paper",
                   help="preset name (paper) or site file%s (default paper)"
                   % (": " + use if use else ""))


def finite(value, name, lo=None, hi=None, unit="", lo_open=False):
    """value if it is a finite number within [lo, hi] (lo excluded with lo_open), else UsageError
    naming the argument, its range and unit. None passes (an option left out)."""
    if value is None:
        return value
    if type(value) not in (int, float):  # argparse gives e.g. a list for "--frames=--"
        raise UsageError("%s: expected a number, got %r" % (name, value))
    if not math.isfinite(value) or (lo is not None and (value < lo or (lo_open and value == lo))) \
            or (hi is not None and value > hi):
        rng = "%s%s, %s]" % ("(" if lo_open else "[", "-inf" if lo is None else "%g" % lo,
                             "inf" if hi is None else "%g" % hi)
        raise UsageError("%s must be in %s%s, got %r" % (name, rng, " " + unit if unit else "",
                                                         value))
    return value


def world_errors(site, mount_error_mm, temp_error_c, seed):
    """The twin's --mount-error-mm, --temp-error-c (the true air within -40..80 C, as a site's)
    and --seed, checked."""
    finite(mount_error_mm, "--mount-error-mm", 0, 1000, "mm")
    finite(temp_error_c, "--temp-error-c", -120, 120, "C")
    if not -40 <= site.temp_c + temp_error_c <= 80:
        raise UsageError("--temp-error-c: the true air (site %g C %+g C) must lie in -40..80 C"
                         % (site.temp_c, temp_error_c))
    if seed < 0:
        raise UsageError("--seed must be >= 0, got %d" % seed)


def writable(path, name):
    """path if a file can be written there (its folder exists and takes files, path is not a
    folder), else UsageError naming the option; checked before a run, not after it. None
    passes."""
    if path is None:
        return None
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise UsageError("%s: %s is a folder, not a file" % (name, path))
    if not os.path.isdir(folder):
        raise UsageError("%s: cannot write %s (no folder %s)" % (name, path, folder))
    if not os.access(folder, os.W_OK) or (os.path.exists(path) and not os.access(path, os.W_OK)):
        raise UsageError("%s: cannot write %s (permission denied)" % (name, path))
    return path


@contextlib.contextmanager
def replacing(path, name):
    """A temporary path beside path (same extension) to write to; it replaces path when the
    block ends without an error, so nothing is left half written; an OSError in the block (or
    the replace) is a UsageError naming the option."""
    writable(path, name)
    folder, base = os.path.split(os.path.abspath(path))
    root, ext = os.path.splitext(base)
    tmp = os.path.join(folder, ".%s.%d.tmp%s" % (root, os.getpid(), ext))
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as e:
        raise UsageError("%s: cannot write %s (%s)" % (name, path, e.strerror or e))
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def folder(path, name):
    """path as a folder that exists (made if need be), else UsageError naming the option."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise UsageError("%s: %s is a file, not a folder" % (name, path))
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as e:
        raise UsageError("%s: cannot make folder %s (%s)" % (name, path, e.strerror or e))
    if not os.access(path, os.W_OK):
        raise UsageError("%s: cannot write in folder %s (permission denied)" % (name, path))
    return path
