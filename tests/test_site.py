"""usloc.site and usloc.coverage: the paper preset, the JSON file on both runtimes, clear
errors."""
import json
import math
import os

import pytest

from conftest import run_micropython
from usloc import coverage, dsp, site

PAPER_VALID = ["B0", "C0", "D0", "B1", "C1", "D1", "B2", "C2", "D2", "C3"]  # paper, section 3


def test_paper_preset_numbers():
    s = site.preset("paper")
    assert [(b.id, b.xyz()) for b in s.beacons] == [(1, (0.0, 0.0, 0.0)), (2, (1800.0, 0.0, 0.0)),
                                                    (3, (900.0, 1500.0, 0.0))]
    assert s.plane_z_mm == 2720.0 and s.beam_half_angle_deg == 35.0
    g = dict((n, (x, y)) for n, x, y in s.grid)
    assert len(g) == 25 and g["A0"] == (-300.0, -250.0) and g["E4"] == (2100.0, 1750.0)
    assert g["C1"] == (900.0, 250.0)


def test_paper_valid_region_from_the_beams():
    s = site.preset("paper")
    valid = [n for n, x, y in s.grid if len(coverage.covering(s, (x, y, 2720.0))) == 3]
    assert valid == PAPER_VALID


def test_cone_edge():
    # at 2720 mm below, a 35 deg half-angle reaches 2720 * tan(35 deg) = 1904.6 mm sideways
    r = 2720.0 * math.tan(math.radians(35.0))
    assert coverage.covers((0, 0, 0), (r - 0.5, 0, 2720.0))
    assert not coverage.covers((0, 0, 0), (r + 0.5, 0, 2720.0))
    assert not coverage.covers((0, 0, 0), (0, 0, -100.0))  # above the ceiling


def test_json_round_trip_and_distance():
    s = site.preset("paper")
    s.calibration["beacon_offset_mm"][2] = -3.5
    s.calibration["beacon_phase_offset"][3] = 0.75
    s.capture.update(refine="edge_phase", phase_offset=1.25)
    s2 = site.from_dict(json.loads(json.dumps(s.to_dict())))
    assert s2.to_dict() == s.to_dict()
    # each beacon's phase offset: the capture's plus its own; its track gets it (x256)
    assert (s2.phase_offset(1), s2.phase_offset(3)) == (1.25, 2.0)
    assert [t.offset_q8 for t in s2.tracks().tracks] == [320, 320, 512]
    # paper eq. (1) at 20 C / 50 %: v = 344.02 m/s; index 1000 -> 344.02 * 6.944 mm, minus 3.5
    assert s2.distance_mm(2, 1000) == pytest.approx(344.02 * 6.944 - 3.5, abs=1e-9)
    assert s2.distance_mm(1, 1000) == pytest.approx(344.02 * 6.944, abs=1e-9)


BAD = [
    ({}, "beacons"),
    ({"beacons": [{"id": 1, "x_mm": 0, "y_mm": 0}] * 2}, "3 or more"),
    ({"beacons": [{"id": 1, "x_mm": 0, "y_mm": 0}, {"id": 1, "x_mm": 1, "y_mm": 0},
                  {"id": 3, "x_mm": 0, "y_mm": 1}]}, "used twice"),
    ({"beacons": [{"id": 1, "x_mm": "0", "y_mm": 0}, {"id": 2, "x_mm": 1, "y_mm": 0},
                  {"id": 3, "x_mm": 0, "y_mm": 1}]}, "beacons[0].x_mm"),
    ({"beacons": [{"id": 0, "x_mm": 0, "y_mm": 0}, {"id": 2, "x_mm": 1, "y_mm": 0},
                  {"id": 3, "x_mm": 0, "y_mm": 1}]}, "beacons[0].id"),
    ({"beacon": []}, "unknown field 'beacon'"),
    ({"beacons": [{"id": 1, "x_mm": 0, "y_mm": 0, "height": 3}, {"id": 2, "x_mm": 1, "y_mm": 0},
                  {"id": 3, "x_mm": 0, "y_mm": 1}]}, "unknown field 'height'"),
    ({"capture": {"window": 125, "bin": 70}}, "capture.bin"),
    ({"capture": {"refine": "cubic"}}, "capture.refine"),
    ({"capture": {"step": 62, "refine": "edge"}}, "needs step 1"),
    ({"capture": {"min_snr_db": 70}}, "capture.min_snr_db"),
    ({"capture": {"window": 300, "bin": 48}}, "capture.window"),
    ({"capture": {"n_samples": 20000}}, "capture.n_samples"),
    ({"grid": None}, "grid: expected a list"),
    ({"calibration": {"beacon_offset_mm": {"02": 1.0}}}, "not a beacon id"),
    ({"environment": {"temp_c": 500}}, "environment.temp_c"),
    ({"calibration": {"beacon_offset_mm": {"9": 1.0}}}, "no beacon with id 9"),
    ({"calibration": {"beacon_phase_offset": {"1": "x"}}}, "calibration.beacon_phase_offset.1"),
    ({"calibration": {"beacon_phase_offset": [1.0]}},
     "calibration.beacon_phase_offset: expected an object"),
    ({"fix_height": True}, "needs plane_z_mm"),
    ({"beam_half_angle_deg": True}, "beam_half_angle_deg"),
]


@pytest.mark.parametrize("patch, words", BAD)
def test_bad_site_errors_name_the_field(patch, words):
    d = site.preset("paper").to_dict()
    if "beacons" in patch or patch == {}:
        d.pop("beacons")
    d.update(patch)
    if patch.get("fix_height"):
        d["plane_z_mm"] = None
    with pytest.raises(site.SiteError) as e:
        site.from_dict(d)
    assert words in str(e.value)


def test_detector_from_capture():
    d = site.preset("paper").to_dict()
    d["capture"].update(step=62, refine="none", min_snr_db=20.0)
    det = site.from_dict(d).detector()
    assert (det.n, det.window, det.step, det.refine) == (2700, 125, 62, dsp.REFINE_NONE)
    assert det.min_snr_q8 == 25600  # 20 dB = power ratio 100, x256
    det = site.preset("paper").detector()
    assert det.refine == dsp.REFINE_EDGE and det.min_snr_q8 == int(256 * 10 ** 1.2 + 0.5)  # 12 dB
    assert det.edge_q8 == 192 and det.phase_min_snr_q8 == 256000  # 0.75, 30 dB


def test_load_errors(tmp_path):
    p = tmp_path / "s.json"
    p.write_text("{not json")
    with pytest.raises(site.SiteError, match="not valid JSON"):
        site.load(str(p))
    with pytest.raises(site.SiteError, match="cannot read"):
        site.load(str(tmp_path / "missing.json"))
    with pytest.raises(site.SiteError, match="unknown site preset"):
        site.preset("moon")


def test_same_file_on_micropython(tmp_path):
    p = tmp_path / "site.json"
    p.write_text(json.dumps(site.preset("paper").to_dict()))
    out = run_micropython("""
from usloc import site, coverage
s = site.load(%r)
print(s.name, len(s.beacons), s.plane_z_mm,
      [n for n, x, y in s.grid if len(coverage.covering(s, (x, y, 2720.0))) == 3])
print("%%.9f" %% s.distance_mm(3, 1234.5))
try:
    site.load(%r)
except site.SiteError as e:
    print("error:", e)
""" % (str(p), str(tmp_path / "nope.json")))
    lines = out.split("\n")
    assert lines[0] == "paper 3 2720.0 %s" % PAPER_VALID
    assert float(lines[1]) == pytest.approx(site.preset("paper").distance_mm(3, 1234.5), abs=1e-6)
    assert lines[2].startswith("error: site file") and "cannot read" in lines[2]


def test_the_field_helpers_name_the_field():
    defaults = {"cs": "PB6", "ce": "PC7"}
    assert site.fields("board", {"cs": "PA4"}, defaults) == {"cs": "PA4", "ce": "PC7"}
    with pytest.raises(site.SiteError, match=r"^board: unknown field 'pin' \(known: ce, cs\)$"):
        site.fields("board", {"pin": 1}, {"cs": "PB6", "ce": "PC7"})
    with pytest.raises(site.SiteError, match=r"^board: expected an object, got 3$"):
        site.fields("board", 3, {})
    assert site.number("address", 7, 0, 255, integer=True) == 7
    with pytest.raises(site.SiteError, match=r"^address: 300 is outside 0\.\.255$"):
        site.number("address", 300, 0, 255, integer=True)
    with pytest.raises(site.SiteError, match=r"^method: one of lsq, closed, got 'x'$"):
        site.one_of("method", "x", ("lsq", "closed"))


def test_a_bad_tag_json_reads_like_a_bad_site_and_gives_the_defaults(tmp_path):
    from conftest import ROOT

    (tmp_path / "a.json").write_text(json.dumps({"board": {"pin": 3}}))
    (tmp_path / "b.json").write_text(json.dumps({"address": 300, "fixes": 5}))
    (tmp_path / "c.json").write_text(json.dumps({"fixes": 5, "board": {"cs": "PA4"}}))
    (tmp_path / "d.json").write_text(json.dumps({"range_epoch": "trigerr"}))
    (tmp_path / "e.json").write_text(json.dumps({"period_from": "kf"}))
    out = run_micropython("""
import sys
sys.path.append(%r)
import tag
for name in ("a", "b", "c", "d", "e"):
    cfg = tag.load_config(%r + "/" + name + ".json", lambda level, m: print(level.decode(), m))
    print(cfg == tag.DEFAULTS, cfg["fixes"], cfg["board"]["cs"])
""" % (os.path.join(ROOT, "device"), str(tmp_path)))
    p = str(tmp_path)
    assert out.split("\n")[:-1] == [
        "ERROR %s/a.json: board: unknown field 'pin' (known: adc, ce, cs, spi); using the "
        "defaults" % p,
        "True -1 PB6",
        "ERROR %s/b.json: address: 300 is outside 0..255; using the defaults" % p,
        "True -1 PB6",
        "False 5 PA4",
        "ERROR %s/d.json: range_epoch: one of arrival, trigger, got 'trigerr'; using the "
        "defaults" % p,
        "True -1 PB6",
        "ERROR %s/e.json: period_from: one of filter, track, got 'kf'; using the defaults" % p,
        "True -1 PB6"]
