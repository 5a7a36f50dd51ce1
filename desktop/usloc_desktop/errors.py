"""InputError: the one base of every desktop error that means the user's input cannot be used
(an argument, a site the twin cannot render, captures too few to calibrate, a room too small to
plan, a board that cannot take the app). `usloc` catches it once, in cli.main, beside
usloc.site.SiteError (the shared package's, which cannot derive from this): one line on stderr,
exit code 2. A ValueError, so library callers may catch that."""


class InputError(ValueError):
    """Input that cannot be used; the message names the argument or the field."""
