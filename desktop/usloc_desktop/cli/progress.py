"""Progress bars for long runs: tqdm on stderr, silent when asked."""
import sys


def bar(quiet=False, **kw):
    """A wrapper iterable -> iterable, or None when quiet."""
    if quiet:
        return None
    from tqdm import tqdm

    return lambda it: tqdm(it, file=sys.stderr, leave=False, **kw)
