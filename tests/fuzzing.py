"""The fuzz suites' hypothesis profiles: "ci" (default) is seeded and derandomized, a few
seconds a suite, the same cases every run; "long" (USLOC_FUZZ=long, as tools/fuzz.py runs it)
draws fresh cases, many more of them. `scaled(n)` is a case count for the profile: n in CI,
USLOC_FUZZ_SCALE times n in the long one."""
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
