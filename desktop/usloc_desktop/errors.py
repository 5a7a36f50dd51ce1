"""InputError: the one base of every error that means the user's input cannot be used (an
argument, a site the twin cannot render, captures too few to calibrate). `usloc` catches it once,
in cli.main: one line on stderr, exit code 2. A ValueError, so library callers may catch that."""


class InputError(ValueError):
    """Input that cannot be used; the message names the argument or the field."""
