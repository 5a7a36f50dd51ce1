"""The fuzz suites' hypothesis profiles: "ci" (default) is seeded and derandomized, a few
seconds a suite, the same cases every run; "long" (USLOC_FUZZ=long, as tools/fuzz.py runs it)
draws fresh cases, many more of them. `scaled(n)` is a case count for the profile: n in CI,
USLOC_FUZZ_SCALE times n in the long one."""
import json
import os

from hypothesis import HealthCheck, settings

LONG = os.environ.get("USLOC_FUZZ") == "long"
SCALE = int(os.environ.get("USLOC_FUZZ_SCALE", "50")) if LONG else 1

settings.register_profile("usloc_ci", derandomize=True, deadline=None, database=None,
                          print_blob=True, suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.function_scoped_fixture])
settings.register_profile("usloc_long", derandomize=False, deadline=None, database=None,
                          print_blob=True, suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.function_scoped_fixture])


def fuzz(n):
    """settings for a property: n examples in CI (derandomized), SCALE x n in the long run."""
    return settings(settings.get_profile("usloc_long" if LONG else "usloc_ci"),
                    max_examples=n * SCALE)


def scaled(n):
    return n * SCALE


def json_paths(d, prefix=()):
    """Every path into a decoded JSON value: its keys and list indices, depth first."""
    out = [prefix] if prefix else []
    items = d.items() if isinstance(d, dict) else enumerate(d) if isinstance(d, list) else ()
    for k, v in items:
        out += json_paths(v, prefix + (k,))
    return out


def replaced(d, path, value):
    """A deep copy of the JSON value d with the item at path set to value."""
    d = json.loads(json.dumps(d))
    at = d
    for k in path[:-1]:
        at = at[k]
    at[path[-1]] = value
    return d
