#!/usr/bin/env python3
"""The fuzz suites' long profile: tests/test_fuzz_*.py with fresh (not derandomized) cases,
--scale times as many as in CI (default 50), or the CI profile with --ci. Prints each
property's cases and time (hypothesis statistics) and the pytest summary.

    .venv/bin/python tools/fuzz.py                 # ~50x the CI cases: several minutes
    .venv/bin/python tools/fuzz.py --scale 200 -k stream
"""
import argparse
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scale", type=int, default=50, help="cases: this many times CI's")
    p.add_argument("--ci", action="store_true", help="the CI profile (derandomized) instead")
    p.add_argument("-k", default=None, help="pytest -k expression (e.g. stream, site, cli)")
    a = p.parse_args()
    if not 1 <= a.scale <= 100000:
        p.error("--scale: 1..100000")
    env = dict(os.environ)
    if not a.ci:
        env.update(USLOC_FUZZ="long", USLOC_FUZZ_SCALE=str(a.scale))
    tests = sorted(os.path.join("tests", f) for f in os.listdir(os.path.join(ROOT, "tests"))
                   if f.startswith("test_fuzz_") and f.endswith(".py"))
    cmd = [sys.executable, "-m", "pytest", "-q", "--hypothesis-show-statistics", "-p",
           "no:cacheprovider"] + tests + (["-k", a.k] if a.k else [])
    t = time.monotonic()
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    for line in r.stdout.splitlines():
        s = line.strip()
        if s.startswith(("tests/", "- during generate phase", "- Stopped because")) or \
                "passed" in s or "failed" in s or s.startswith(("FAILED", "E ")):
            print(line)
    print("fuzz: %s profile, %.0f s" % ("CI" if a.ci else "long x%d" % a.scale,
                                       time.monotonic() - t))
    if r.returncode:
        print(r.stdout[-4000:], r.stderr[-2000:], file=sys.stderr)
    return r.returncode


if __name__ == "__main__":
    sys.exit(main())
