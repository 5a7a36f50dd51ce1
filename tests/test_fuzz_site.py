"""Fuzz: the site loader (usloc.site.loads / from_dict / load) on any bytes, any JSON and the
paper's site with any field replaced or added: a Site or a SiteError naming the field, at most
200 characters, never another exception; the same outcome on MicroPython. Profiles:
tests/fuzzing.py."""
import json
import random

from hypothesis import given, strategies as st

from conftest import run_micropython
from fuzzing import fuzz, json_paths, replaced, scaled
from usloc import site as sitemod

PAPER = sitemod.preset("paper").to_dict()
NASTY = [None, True, False, 0, -1, 1, 255, 256, 2 ** 31, 10 ** 400, -10 ** 400, 0.5, -0.0, 1e-300,
         1e300, -1e300, 1e6, 2.5e5, -2.5e5, 3e5, "", "x" * 300, "edge_phase", "2", [], [1, 2],
         {}, {"x": 1}, [[[[[[[[[[]]]]]]]]]], {"id": 1, "x_mm": 0, "y_mm": 0}]

leaves = st.one_of(st.none(), st.booleans(), st.integers(-10 ** 30, 10 ** 30),
                   st.integers(), st.floats(), st.text(max_size=50), st.sampled_from(NASTY))
json_values = st.recursive(leaves, lambda inner: st.one_of(
    st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=12), inner, max_size=5)),
    max_leaves=20)


PATHS = json_paths(PAPER)


def _outcome(d):
    try:
        return sitemod.from_dict(d)
    except sitemod.SiteError as e:
        m = str(e)
        assert 0 < len(m) <= sitemod.MAX_MESSAGE, m
        return m


def _where(path):
    """The name a message for a bad value at path starts with: the top-level field."""
    return "site" if not path else str(path[0])


@fuzz(300)
@given(path=st.sampled_from(PATHS), value=json_values)
def test_any_field_replaced_is_a_site_or_an_error_naming_it(path, value):
    got = _outcome(replaced(PAPER, path, value))
    if isinstance(got, str):
        assert got.startswith(_where(path)), (path, value, got)
    else:  # taken: then it reads back the same
        assert sitemod.from_dict(got.to_dict()).to_dict() == got.to_dict()


@fuzz(150)
@given(path=st.sampled_from([()] + [p for p in PATHS if isinstance(p[-1], str)]),
       key=st.text(min_size=1, max_size=300), value=json_values)
def test_an_unknown_field_anywhere_is_named(path, key, value):
    d = json.loads(json.dumps(PAPER))
    at = d
    for k in path[:-1] if path else ():
        at = at[k]
    at = at[path[-1]] if path else at
    if not isinstance(at, dict) or key in at or (path and path[-1] in (
            "beacon_offset_mm", "beacon_phase_offset")):
        return
    at[key] = value
    got = _outcome(d)
    assert isinstance(got, str) and "unknown field" in got and got.startswith(_where(path))


@fuzz(300)
@given(data=st.one_of(st.binary(max_size=2000), json_values.map(
    lambda v: json.dumps(v).encode()), st.builds(
    lambda n, c: c * n, st.integers(0, 40000), st.sampled_from([b"[", b"{\"a\":", b"\"", b"\\"]))))
def test_any_bytes_are_a_site_or_a_short_site_error(data):
    try:
        d = sitemod.loads(data)
    except sitemod.SiteError as e:
        assert 0 < len(str(e)) <= sitemod.MAX_MESSAGE and str(e).startswith("site: ")
        return
    _outcome(d)


def _cases(n, seed):
    """n sites for both runtimes: the paper's with one field replaced by a nasty JSON value
    (finite numbers only: MicroPython's json has no NaN or Infinity), some raw texts."""
    rng = random.Random(seed)
    texts = []
    for _ in range(n):
        path = rng.choice(PATHS)
        value = rng.choice(NASTY + [rng.uniform(-1e7, 1e7), rng.randrange(-300, 300)])
        texts.append(json.dumps(replaced(PAPER, path, value)))
    texts += ["[" * 40 + "]" * 40, '{"beacons": ' * 20, "\u00e9", '{"name": "\u00e9"}' * 3]
    return texts


def _syntax(line):
    return line.split(" (")[0] if "not valid JSON" in line else line


def test_micropython_gives_the_same_outcomes(tmp_path):
    texts = _cases(scaled(300), 15)
    path = tmp_path / "cases.jsonl"
    path.write_bytes(b"\n".join(t.encode("utf-8") for t in texts) + b"\n")
    out = run_micropython("""
from usloc import site
with open(%r, "rb") as f:
    for line in f:
        try:
            s = site.from_dict(site.loads(line[:-1]))
            print("ok", len(s.beacons), s.capture["n_samples"])
        except site.SiteError as e:
            m = str(e)
            print("error", len(m) <= 200, m)
        except Exception as e:
            print("BUG", repr(e))
""" % str(path), timeout=300)
    # the whole message alike, but a JSON syntax error's own words (each runtime's parser's)
    got = [_syntax(g) for g in out.strip().split("\n")]
    want = []
    for t in texts:
        try:
            s = sitemod.from_dict(sitemod.loads(t.encode("utf-8")))
            want.append("ok %d %d" % (len(s.beacons), s.capture["n_samples"]))
        except sitemod.SiteError as e:
            want.append(_syntax("error True %s" % str(e)))
    assert got == want
    assert sum(w.startswith("ok") for w in want) > 10 and sum(w.startswith("error")
                                                              for w in want) > 100
