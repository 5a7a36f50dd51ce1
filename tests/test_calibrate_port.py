"""`usloc calibrate --port` end to end on a virtual board whose world differs from the site the
tag believes: beacons mounted up to 5 mm off, the air 3 C warmer, two emitters 300 Hz off
resonance. The tag runs the site calibrated in the twin without those errors (a factory
calibration); the session moves the virtual tag over the grid through --place-file, fits, and
the calibrated site, deployed, puts the tag's own fixes at points the session never visited
within the campaign's figure (RMS 2.7 mm vs truth with --survey, README "The twin"). Also: the
port unplugged mid-session (what was kept is said and saved, exit 2, no site written) and the
session resumed from it."""
import json
import math
import os
import statistics
import threading
import time

import pytest
import serial

from usloc import site as sitemod
from usloc_desktop.analysis import calibration, campaign
from usloc_desktop.board import collect
from usloc_desktop.board import deploy as deploy_mod
from usloc_desktop.board import stream
from usloc_desktop.board.placement import PlacementFile, write
from usloc_desktop.board.vboard import launch
from usloc_desktop.cli import main
from usloc_desktop.cli.monitor import calibrated_site

from conftest import started_boards

SEED = 3
# emitter resonances: real parts differ by a few hundred Hz (README "The twin")
F_TX_HZ = {1: 39700.0, 2: 40000.0, 3: 40300.0}
HELD_OUT = [(600.0, 500.0), (1200.0, 500.0), (900.0, 0.0), (1500.0, 200.0)]


@pytest.fixture(scope="module")
def errant_board(tmp_path_factory):
    """(board, placement file, factory site path, the twin World of the board's world): the
    tag app running the factory site, standing where the placement file says."""
    from usloc_desktop.twin.world import World

    tmp_path = tmp_path_factory.mktemp("errant")

    site = sitemod.preset("paper")
    built = campaign.perturbed_site(site, 5.0, SEED)
    factory = str(tmp_path / "factory.json")
    calibrated_site(site, SEED + 100, factory)
    place = str(tmp_path / "place.txt")
    write(place, (900.0, 250.0, 2720.0))
    gen = started_boards(lambda s, n, **kw: launch(s, str(tmp_path / ("b%d" % n)), **kw))
    start = next(gen)
    physics = {"temp_c": site.temp_c + 3.0, "beacon_f_tx_hz": F_TX_HZ}
    board, _ = start(built, seed=SEED, trajectory=PlacementFile(place, (0, 0, 0)),
                     keep_log=False, physics=physics)
    deploy_mod.deploy(board.device, factory, tag_options={"period_from": "track"},
                      log=lambda *_: None, start=True)
    yield board, place, factory, World(built, seed=SEED + 1, **physics)
    for _ in gen:
        pass


def fix_errors(port, place, points, n=10):
    """Per point: the mean 3-D error (mm) of n settled fixes against the point (what the host
    had buffered before the move dropped, the first 3 settled fixes after it skipped: a loaded
    machine can leave more than 3 fixes of the last point unread; CI once saw a 127.8 mm mean at
    the fourth point, as two fixes of the third, 670 mm away, among ten would give)."""
    out = []
    with serial.Serial(port, 115200, timeout=0.2) as s:
        for x, y in points:
            write(place, (x, y, 2720.0))
            s.reset_input_buffer()
            p = stream.StreamParser()
            got = []
            skip = 3
            end = time.monotonic() + 30
            while len(got) < n and time.monotonic() < end:
                for r in p.feed(s.read(4096)):
                    if r["type"] == "fix" and r["valid"] and r["settled"]:
                        if skip:
                            skip -= 1
                        else:
                            got.append(math.dist((r["x_mm"], r["y_mm"], r["z_mm"]),
                                                 (x, y, 2720.0)))
            assert len(got) >= n
            out.append(statistics.mean(got[:n]))
    return out


def rms(v):
    return math.sqrt(statistics.mean([e * e for e in v]))


def test_calibrated_site_brings_the_fixes_within_the_campaigns_figures(errant_board, tmp_path,
                                                                        capsys):
    from usloc_desktop.analysis import pipelines

    board, place, factory, world = errant_board
    before = fix_errors(board.device, place, HELD_OUT)
    out = str(tmp_path / "site.json")
    rc = main(["calibrate", "--port", board.device, "--site", factory, "--out", out,
               "--place-file", place, "--ranges", "20", "--survey", "--phase"])
    said = capsys.readouterr()
    text = said.out
    assert rc == 0, (said.err, board.status())
    cal_site = sitemod.load(out)
    # the table: the 10 points every beacon covers, each with its fix error and residuals
    rows = [ln for ln in text.splitlines() if ln[:2] in ("B0", "C0", "D0", "B1", "C1", "D1",
                                                       "B2", "C2", "D2", "C3")]
    assert len(rows) == 10
    # the 3 C: speed of sound +0.53 %, the factory scale 1.000: now ~1.003 less the mounts'
    assert 1.001 < cal_site.calibration["scale"] < 1.006
    # each beacon's phase offset (the tag's ranges with refine edge_phase against refine edge,
    # at the grid points) against the twin's own fit on the same world's frames (on-axis
    # captures, numpy pipeline): measured 0.04, 0.29, 0.17 samples apart (the shape constant
    # varies a little with the angle the beacon is heard at); a period is 6.25 samples, the tag
    # needs them within ~1.5
    pl = pipelines.usloc()
    pl.configure(cal_site.capture)
    po, own = calibration.phase_offsets(calibration.captures(world, cal_site), pl)
    for b in cal_site.ids():
        assert abs(cal_site.phase_offset(b) - (po + own[b])) < 0.5, (b, po, own)
    # and the session's ranges are saved beside the site
    saved = json.load(open(str(tmp_path / "site.ranges.json")))
    assert len(saved["points"]) == 10 and all(p["complete"] for p in saved["points"])
    assert all(len(r) >= 20 for p in saved["points"] for r in p["ranges"].values())
    deploy_mod.deploy_config(board.device, cal_site, {"period_from": "track"}, [],
                             lambda *_: None)
    deploy_mod.start_app(board.device)
    after = fix_errors(board.device, place, HELD_OUT)
    # measured (seed 3): before 19.5-20.1 mm (RMS 19.8), after 1.7-2.8 (RMS 2.2)
    assert rms(before) > 10.0, before
    assert rms(after) < 2.7 and max(after) < 4.0, after


def test_unplugged_mid_session_saves_what_it_kept_and_resumes(errant_board, tmp_path, capsys):
    board, place, factory, _ = errant_board
    try:  # whatever the test before left
        collect.deploy_site(board.device, sitemod.load(factory))
    except deploy_mod.DeployError as e:
        pytest.fail("%s\n%s" % (e, board.status()))
    out = str(tmp_path / "site.json")
    ranges = str(tmp_path / "r.json")
    args = ["calibrate", "--port", board.device, "--site", factory, "--out", out,
            "--place-file", place, "--ranges", "8", "--points", "B0,C0,D0,C1",
            "--resume", ranges]

    def unplug_after_two_points():
        end = time.monotonic() + 60
        while time.monotonic() < end:
            try:
                if sum(p["complete"] for p in json.load(open(ranges))["points"]) >= 2:
                    break
            except (OSError, ValueError):
                pass
            time.sleep(0.01)
        board.unplug()

    t = threading.Thread(target=unplug_after_two_points)
    t.start()
    rc = main(args)
    t.join()
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert rc == 2 and err.startswith("usloc calibrate: error: %s went away" % board.device)
    assert "kept 2 complete points (B0, C0), saved them to %s; go on with --resume %s" \
        % (ranges, ranges) in err
    assert not os.path.exists(out)
    assert [p["name"] for p in json.load(open(ranges))["points"] if p["complete"]] == \
        ["B0", "C0"]
    board.replug()  # the tag app ran on; the same session goes on from the file
    rc = main(args)
    cap = capsys.readouterr()
    assert rc == 0, (cap.err, board.status())
    assert "2 points already measured (B0, C0)" in cap.err and "B0: waiting" not in cap.err
    cal = sitemod.load(out).calibration
    saved = json.load(open(ranges))["points"]
    assert [p["name"] for p in saved] == ["B0", "C0", "D0", "C1"]
    # the site was fitted from the saved ranges (the fit is reproduced from the file alone)
    site = sitemod.load(factory)
    again = calibration.fit_points(site, [dict(p, ranges=dict((int(b), v) for b, v in
                                                              p["ranges"].items()))
                                          for p in saved], min_ranges=3)
    assert abs(again["scale"] - cal["scale"]) < 1e-12


def test_bad_port_input_is_one_line_exit_2(tmp_path, capsys):
    site = str(tmp_path / "s.json")
    with open(site, "w") as f:
        json.dump(sitemod.preset("paper").to_dict(), f)
    cases = [
        (["--port", str(tmp_path / "nope"), "--out", str(tmp_path / "o.json")],
         "--port: cannot open"),
        (["--port", "x", "--out", site], "is the --site file"),
        (["--port", "x", "--out", str(tmp_path / "o.json"), "--points", "A0,Z9"],
         "--points: 'Z9' is neither a grid point"),
        (["--port", "x", "--out", str(tmp_path / "o.json"), "--ranges", "1"], "--ranges"),
        (["--port", "x"], "--port needs --out"),
    ]
    for extra, want in cases:
        rc = main(["calibrate", "--site", site] + extra)
        err = capsys.readouterr().err
        assert rc == 2 and err.count("\n") == 1 and want in err, (extra, err)
    bad = tmp_path / "r.json"
    bad.write_text('{"kind": "usloc calibrate ranges", "board_calibration": {}, "points": []}')
    rc = main(["calibrate", "--site", site, "--port", "x", "--out", str(tmp_path / "o.json"),
               "--resume", str(bad)])
    err = capsys.readouterr().err
    assert rc == 2 and "another calibration on the board" in err and err.count("\n") == 1
    assert not os.path.exists(tmp_path / "o.json")
