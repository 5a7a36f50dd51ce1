"""`usloc drive` and its paths: the tag app on a virtual board driven through the twin, its
$USLOC and $USKF records equal to the same tag code on CPython fed the same frames; the built-in
paths' speeds and accelerations; an uneven floor the tag rides; bad trajectory files and floors
are one line and exit 2."""
import json
import math
import sys

import numpy as np
import pytest

from conftest import ROOT
from usloc import coverage, radio, records, site as sitemod
from usloc_desktop import cli
from usloc_desktop.board import drive, stream


def run_cli(capsys, *argv):
    rc = cli.main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize("text, message", [
    ("t_s,x_mm\n0,900\n1,900\n", "header must be t_s,x_mm,y_mm, got t_s,x_mm"),
    ("t_s,x_mm,y_mm\n0,900,500\n1,900\n", "line 3: expected 3 numbers t_s,x_mm,y_mm"),
    ("t_s,x_mm,y_mm\n0,900,500\n1,910,500\n1,920,500\n", "line 4: time 1 s is not after 1 s"),
    ("t_s,x_mm,y_mm\n0,900,500\n1,9000,500\n", "line 3: (9000, 500) mm is outside"),
    ("t_s,x_mm,y_mm\n0,900,nan\n1,900,500\n", "line 2: expected 3 numbers"),
    ("t_s,x_mm,y_mm\n0,900,500\n", "a header line and at least 2 rows"),
    ("t_s,x_mm,y_mm\n0,900,500\n0.5,910,500\n", "lasts 0.5 s; a drive needs at least 1 s"),
])
def test_bad_trajectory_files_are_one_line_and_exit_2(capsys, tmp_path, text, message):
    path = tmp_path / "t.csv"
    path.write_text(text)
    rc, out, err = run_cli(capsys, "drive", "--trajectory", str(path))
    assert (rc, out) == (2, "") and err.count("\n") == 1, err
    assert err.startswith("usloc drive: error: %s: " % path) and message in err, err


@pytest.mark.parametrize("value", ["-1", "60", "nan"])
def test_a_floor_out_of_range_is_one_line_and_exit_2(capsys, value):
    rc, out, err = run_cli(capsys, "drive", "--floor-mm", value)
    assert (rc, out) == (2, "") and err.count("\n") == 1, err
    assert err.startswith("usloc drive: error: --floor-mm must be in [0, 50] mm, got "), err


def test_a_tag_app_that_does_not_start_is_one_line_and_exit_2(capsys, monkeypatch):
    # the virtual board left at its REPL (nothing deployed: an app that did not start or stopped
    # at once looks so from its port): no fix within FIRST_FIX_S is an error, not a table of
    # zeros (it had been "period_slips 0", exit 0)
    from usloc_desktop.board import deploy

    monkeypatch.setattr(deploy, "deploy", lambda *a, **k: None)
    monkeypatch.setattr(drive, "FIRST_FIX_S", 3.0)
    rc, out, err = run_cli(capsys, "drive", "--seconds", "2", "--seed", "1")
    assert (rc, out) == (2, "") and err.count("\n") == 1, (rc, out, err)
    assert err.startswith("usloc drive: error: the tag app on the virtual board gave no fix in "
                          "3 s"), err
    assert "monitor: 0 records" in err, err


def test_a_trajectory_file_is_linear_between_rows_and_lasts_the_file(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("t_s,x_mm,y_mm\n0.5,800,400\n1.5,1000,600\n\n3.5,1000,400\n")
    p = drive.load_csv(str(path), sitemod.preset("paper"))
    assert p.duration_s == 3.0
    assert p.position(0) == (800.0, 400.0, 2720.0)
    assert p.position(0.5e6) == pytest.approx((900.0, 500.0, 2720.0))
    assert p.position(2.0e6) == pytest.approx((1000.0, 500.0, 2720.0))
    assert p.position(9e6) == (1000.0, 400.0, 2720.0)  # held after the end


def test_the_cli_names_the_built_in_paths():
    from usloc_desktop.cli import drive as cli_drive

    assert cli_drive.PATHS == drive.PATHS


def _motion(p, seconds=12.0, dt=0.002):
    t = np.arange(0, seconds, dt)
    xy = np.array([p.position(s * 1e6)[:2] for s in t])
    v = np.diff(xy, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    return xy, np.hypot(*v.T), np.hypot(*a.T)


def test_builtin_paths_keep_their_speeds_accelerations_and_the_coverage():
    s = sitemod.preset("paper")
    for name in drive.PATHS:
        xy, v, a = _motion(drive.builtin(name, s, 1000.0, 12.0))
        assert min(len(coverage.covering(s, (x, y, 2720.0))) for x, y in xy) == 3, name
        if name in ("circle", "square"):
            assert np.allclose(v, 1000.0, rtol=0.01), (name, v.min(), v.max())
    # stop-and-go and line: ramps at 2 m/s^2 (the sampled path's own differences: 2 ms steps)
    for name in ("stop-and-go", "line"):
        xy, v, a = _motion(drive.builtin(name, s, 2000.0, 12.0))
        assert a.max() <= 2000.0 * 1.01 and v.min() < 1.0, (name, a.max())
    # the square's turns: 2 m/s^2 sideways around each arc (velocity differences 20 ms apart)
    xy, _, _ = _motion(drive.builtin("square", s, 1000.0, 12.0))
    vel = np.diff(xy, axis=0) / 0.002
    a = np.hypot(*(vel[10:] - vel[:-10]).T) / 0.02
    assert 1800 < np.median(a[a > 500]) < 2200 and a.max() < 2600  # chords: +-25 % locally
    p = drive.builtin("ellipse", s, 0.0, 5.0)
    assert p.position(0) == p.position(4e6)  # standing still


def test_an_uneven_floor_lifts_the_tag_by_its_formula_on_paths_and_files(tmp_path):
    # --floor-mm A: z = plane + A sin(2 pi x / W) sin(2 pi y / W), W = 1 m, on built-in paths
    # and trajectory files alike; the ellipse at 1 m/s spans most of +-A
    s = sitemod.preset("paper")
    k = 2 * math.pi / drive.FLOOR_WAVE_MM
    csv = tmp_path / "t.csv"
    csv.write_text("t_s,x_mm,y_mm\n0,800,400\n2,1000,600\n")
    for p in (drive.builtin("ellipse", s, 1000.0, 6.0, 2.0), drive.load_csv(str(csv), s, 2.0)):
        z = []
        for t in np.arange(0.0, 2.0, 0.01):
            x, y, zt = p.position(t * 1e6)
            assert zt == pytest.approx(2720.0 + 2.0 * math.sin(k * x) * math.sin(k * y),
                                       abs=1e-9)
            z.append(zt - 2720.0)
        assert max(np.abs(z)) <= 2.0
    assert np.ptp(z) > 0.5 and drive.builtin("line", s, 1000.0, 6.0).floor_mm == 0.0
    p = drive.builtin("ellipse", s, 1000.0, 6.0, 2.0)
    assert np.ptp([p.position(t * 1e6)[2] for t in np.arange(0.0, 6.0, 0.01)]) > 3.0


def test_the_board_rides_an_uneven_floor(tmp_path):
    # 4 s on the ellipse at 1 m/s over a floor uneven by +-2 mm: the truth is the floor, the
    # filter's z nearer it than a flat floor, its xy under the least-squares fixes', no slip
    from usloc_desktop.cli.monitor import calibrated_site
    from usloc_desktop.twin.world import World

    site = sitemod.preset("paper")
    cal = str(tmp_path / "site.json")
    calibrated_site(site, 3, cal)
    path = drive.builtin("ellipse", site, 1000.0, 4.0, 2.0)
    fix, kf, served = drive.drive(site, cal, path, seed=2)
    fig = drive.evaluate(World(site, seed=2), path, fix, kf, served)
    # the filter's z against a flat floor, over the records fig's figures take (from the first
    # fix settled for both solvers on: drive.evaluate)
    start = max(fig["settling_fixes"], fig["lsq_settling_fixes"])
    settled = [q for q in (kf.get(r["seq"]) for r in fix[start:]) if q and q["running"]]
    flat = float(np.sqrt(np.mean([(q["z_mm"] - 2720.0) ** 2 for q in settled])))
    print("floor +-2 mm, 1 m/s, 4 s: filter z rms %.2f mm against the floor, %.2f against a "
          "flat one; xy %.2f, lsq xy %.2f" % (fig["z_rms_mm"], flat, fig["xy_rms_mm"],
                                              fig["lsq_xy_rms_mm"]))
    assert fig["z_rms_mm"] < 0.8 * flat, (fig, flat)
    assert fig["xy_rms_mm"] < fig["lsq_xy_rms_mm"] and fig["period_slips"] == 0, fig


def corridor():
    """The paper's triangle and two more beacons continuing its lattice along x (1800 mm
    apart, 1500 mm between the rows): a site a robot crosses from one beacon triple to the
    next."""
    d = sitemod.preset("paper").to_dict()
    d["beacons"] += [{"id": 4, "x_mm": 2700.0, "y_mm": 1500.0, "z_mm": 0.0},
                     {"id": 5, "x_mm": 3600.0, "y_mm": 0.0, "z_mm": 0.0}]
    return sitemod.from_dict(d)


def test_the_board_hands_over_between_beacons_without_a_slip(tmp_path):
    # 10 s on the corridor's ellipse at 0.5 m/s: the tag changes its beacon triple as it goes,
    # and each beacon taken up again starts its track on the filter's prediction of it, not on
    # its first coarse estimates alone (usloc.track: 4 slips and 10 mm at most before)
    from usloc_desktop.cli.monitor import calibrated_site
    from usloc_desktop.twin.world import World

    site = corridor()
    cal = str(tmp_path / "site.json")
    calibrated_site(site, 2, cal)
    path = drive.builtin("ellipse", site, 500.0, 10.0)
    fix, kf, served = drive.drive(site, cal, path, seed=1)
    fig = drive.evaluate(World(site, seed=1), path, fix, kf, served)
    triples = [tuple(sorted(b["id"] for b in r["beacons"])) for r in fix[1:]]  # after the scan
    changes = sum(a != b for a, b in zip(triples, triples[1:]))
    print("corridor, 0.5 m/s, 10 s: %d changes of the beacon triple (%d beacons); %s"
          % (changes, len(set(sum(triples, ()))), fig))
    assert changes >= 4 and len(set(sum(triples, ()))) == 5
    assert fig["period_slips"] == 0 and fig["xy_max_mm"] < 6.0, fig
    assert fig["xy_rms_mm"] < 0.5 * fig["lsq_xy_rms_mm"], fig


def test_fixes_after_the_paths_end_are_left_out_of_the_figures():
    # 1 s along x at 1 m/s, then fixes for 0.3 s more placed where a robot that drove on would
    # be: the path holds the robot at its end (an instant stop, as none can), so those fixes
    # would read 0-300 mm off; the figures are the fixes' within the path, exact here (0 mm)
    from usloc_desktop.twin.world import World

    site = sitemod.preset("paper")
    world = World(site)
    path = drive.Path([0.0, 1.0], [600.0, 1600.0], [500.0, 500.0], 2720.0)
    fix, served, kf = [], [], {}
    for seq in range(32):  # a fix every 41.23 ms: 24 within the path, 8 after its end
        t_us = seq * 41230.0
        x = 600.0 + t_us * 1e-3  # driving on at 1 m/s
        ranges = []
        for k, b in enumerate(site.beacons):
            xyz = (x, 500.0, 2720.0)
            served.append((t_us + 13744.0 * k, b"", b.id, xyz, b""))
            ranges.append({"distance_mm": world.true_distance_mm(b.id, xyz), "reason": "ok"})
        fix.append({"seq": seq, "beacons": ranges, "valid": True, "settled": True, "x_mm": x,
                    "y_mm": 500.0, "z_mm": 2720.0, "t_ms": t_us / 1e3})
        kf[seq] = {"state": 1, "running": True, "gated": 0, "x_mm": x, "y_mm": 500.0,
                   "z_mm": 2720.0, "epoch_us": t_us}
    fig = drive.evaluate(world, path, fix, kf, served)
    assert fig["fixes"] == 32 and fig["period_slips"] == 0, fig
    # the filter's at its epochs: exact; the least-squares fixes stand at their first trigger,
    # 13.7 ms + ~8 ms of flight before their ranges' mean arrival (evaluate's instant): ~22 mm
    assert fig["xy_max_mm"] < 1e-6 and 20.0 < fig["lsq_xy_max_mm"] < 25.0, fig
    assert (fig["ambiguous_ranges"], fig["lsq_invalid_fixes"]) == (0, 0), fig
    # a range withheld as an ambiguous pick (the tag's `ambiguous`: no distance, the fix without
    # it invalid) within the path and one after its end: only the first counts
    for seq in (5, 30):
        fix[seq]["beacons"][1] = {"distance_mm": None, "reason": "ambiguous"}
        fix[seq]["valid"] = False
    fig = drive.evaluate(world, path, fix, kf, served)
    assert (fig["ambiguous_ranges"], fig["lsq_invalid_fixes"], fig["period_slips"]) == (1, 1, 0)


def test_a_beacon_over_the_middle_leaves_the_paths_and_no_room_is_one_line_and_exit_2(
        capsys, tmp_path):
    # the paths' size is from the beacons round the centroid: one hung over the middle (the
    # paper's three and a fourth at their centroid) had made it 0 mm, every leg empty and
    # builtin loop for ever; beacons all within a few mm of each other have no room at all
    paper = sitemod.preset("paper")
    four = sitemod.preset("paper")
    four.beacons.append(sitemod.Beacon(4, 900.0, 500.0, 0.0))
    for name in drive.PATHS:
        a, b = drive.builtin(name, paper, 1000.0, 6.0), drive.builtin(name, four, 1000.0, 6.0)
        assert [a.position(t * 1e5) for t in range(60)] == [b.position(t * 1e5)
                                                          for t in range(60)], name
    tight = sitemod.preset("paper")
    for b, (x, y) in zip(tight.beacons, ((0.0, 0.0), (10.0, 0.0), (5.0, 8.0))):
        b.x_mm, b.y_mm = x, y
    site = tmp_path / "tight.json"
    site.write_text(json.dumps(tight.to_dict()))
    rc, out, err = run_cli(capsys, "drive", "--site", str(site), "--path", "square")
    assert (rc, out) == (2, "") and err.count("\n") == 1, err
    assert err.startswith("usloc drive: error: --path: the site's beacons are within 5 mm of "
                          "their centroid: no room for a built-in path"), err
    assert drive.builtin("square", tight, 0.0, 5.0).position(0)[:2] == (5.0, 8.0 / 3)


def test_the_readme_table_tool_spans_each_cell_over_the_seeds():
    # tools/drive_table.py: each cell min-max over the seeds at the README's precision, one
    # figure when they read the same; each seed's rms and slips last; its --seeds / --rows
    import importlib.util

    spec = importlib.util.spec_from_file_location("drive_table",
                                                  ROOT + "/tools/drive_table.py")
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    keys = [k for _, k, _ in tool.COLUMNS]
    a = dict.fromkeys(keys, 1.0) | {"xy_rms_mm": 2.134, "period_slips": 1, "z_rms_mm": 0.251}
    b = dict.fromkeys(keys, 1.0) | {"xy_rms_mm": 2.41, "period_slips": 2, "z_rms_mm": 0.254}
    lines = tool.table([("square 1.0 m/s", "square", 1.0)], {("square", 1.0): {2: b, 1: a}})
    assert lines[0].count("|") == lines[1].count("|") == len(tool.COLUMNS) + 3
    assert lines[2] == ("| square 1.0 m/s | 2.1-2.4 | 1.0 | 1.0 | 0.25 | 1-2 | 1 | 1 | 1 | 1.0 "
                        "| 1.0 | 1.00 | 1 | 1.0 | 2.13 (1), 2.41 (2) |")
    assert tool.seeds_arg("6-10") == [6, 7, 8, 9, 10] and tool.seeds_arg("1,3") == [1, 3]
    assert tool.rows_arg("square:1.0,ellipse:0") == [("square 1.0 m/s", "square", 1.0),
                                                     ("standing", "ellipse", 0.0)]
    with pytest.raises(SystemExit):
        tool.main(["--seeds", "one"])


def test_a_frame_is_rendered_where_the_robot_is_when_the_burst_reaches_it():
    # a line at 2 m/s straight away from beacon 1 (x along the line, z fixed): the burst
    # emitted at te catches the tag at t with c (t - te) = |p(t) - b|, here
    # c (t - te) = d0 + v (t - t_start) in the line's own direction: closed form, against
    # world_server.arrival_us's fixed point; the world server renders the frame at p(t)
    from usloc_desktop.board import world_server
    from usloc_desktop.twin.world import World

    site = sitemod.preset("paper")
    world = World(site, seed=1)
    b = world.position(1)
    z = 2720.0
    horiz = math.hypot(900.0 - b[0], 500.0 - b[1])
    ux, uy = (900.0 - b[0]) / horiz, (500.0 - b[1]) / horiz
    path = drive.Path([0.0, 1.0], [900.0, 900.0 + 2000.0 * ux], [500.0, 500.0 + 2000.0 * uy], z)
    c = world.sound_mps * 1e-3  # mm/us
    for t_trig in (0.0, 300000.0, 700000.0):
        te = t_trig + world.params["latency_us"]
        # horizontal distance h(t) = horiz + v t (v = 2e-3 mm/us), vertical dz: solve
        # c^2 (t - te)^2 = (horiz + v t)^2 + dz^2 for t > te
        v = 2e-3
        dz = z - b[2]
        qa = c * c - v * v
        qb = -2 * c * c * te - 2 * horiz * v
        qc = c * c * te * te - horiz * horiz - dz * dz
        t = (-qb + math.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa)
        got = world_server.arrival_us(path, b, te, world.sound_mps)
        assert got == pytest.approx(t, abs=1e-3)  # a nanosecond
        assert 7000.0 < got - te < 11000.0  # 8-11 ms of flight: 16-22 mm at 2 m/s
        server = world_server.WorldServer(site, world, path)
        try:
            pkt = bytes(radio.encode_into(bytearray(radio.PAYLOAD_BYTES), site.network, 1, 0))
            server.frame_for(pkt, int(t_trig))
        finally:
            server.close()
        xyz = server.served[-1][3]  # where the frame was rendered
        assert xyz == pytest.approx(path.position(t), abs=1e-4)
        assert math.dist(xyz, path.position(t_trig)) > 15.0  # not at the trigger


class _Replay:
    """The virtual hardware face fed the frames a world server served, in order (the clock as
    hw_virtual's)."""

    def __init__(self, served, period):
        self.served = served
        self.period = period
        self.t_us = 0
        self.i = 0
        self.buf = None

    def now_us(self):
        return self.t_us

    def start(self, pkt, buf):
        t, _pkt, emitter, _xyz, frame = self.served[self.i]
        assert t == self.t_us and radio.decode(bytes(pkt))[1] == radio.decode(_pkt)[1]
        buf[:] = frame
        self.i += 1
        self.buf = buf

    def wait(self):
        self.t_us = (self.t_us + self.period) & 0x3FFFFFFF
        return self.buf


class _Out:
    def __init__(self):
        self.data = bytearray()

    def write(self, b):
        self.data += bytes(b)


def test_the_board_drives_as_cpython_and_the_filter_beats_the_fixes(tmp_path, monkeypatch):
    # 4 s on the demo's ellipse at 0.5 m/s through the twin: every $USLOC and $USKF record of the
    # MicroPython board equals device/tag.py on CPython fed the same frames, and the filter's
    # xy error (rms, from the first settled fix on) is under the least-squares fixes'
    from usloc import _mp
    from usloc_desktop.cli.monitor import calibrated_site
    from usloc_desktop.twin.world import World

    site = sitemod.preset("paper")
    cal = str(tmp_path / "site.json")
    calibrated_site(site, 8, cal)
    path = drive.builtin("ellipse", site, 500.0, 4.0)
    fix, kf, served = drive.drive(site, cal, path, seed=7)
    assert len(fix) == len(kf) == int(4.0 / 0.04123)
    monkeypatch.setitem(sys.modules, "micropython", _mp.micropython)
    monkeypatch.syspath_prepend(ROOT + "/device")
    import tag

    csite = sitemod.load(cal)
    out = _Out()
    t = tag.Tag(csite, _Replay(served, sitemod.period_us(csite.capture)), out,
                dict(tag.DEFAULTS, range_epoch="arrival"), records.Encoder())
    for _ in fix:
        t.fix()
    recs = stream.StreamParser().feed(out.data)
    assert [r for r in recs if r["type"] == "fix"] == [dict(r, rx_time=None) and
                                                       {k: v for k, v in r.items()
                                                        if k != "rx_time"} for r in fix]
    assert [r for r in recs if r["type"] == "filtered"] == \
        [{k: v for k, v in kf[r["seq"]].items() if k != "rx_time"} for r in fix]
    fig = drive.evaluate(World(site, seed=7), path, fix, kf, served)
    assert fig["fixes"] == len(fix) and 23.0 < fig["fix_hz"] < 25.0
    assert fig["xy_rms_mm"] < fig["lsq_xy_rms_mm"], fig
    assert math.isfinite(fig["pkf_xy_rms_mm"])
    # period slips are counted where the errors are, from the first settled fix on; the
    # settling fixes' (settled 0: "may be a period off") apart. A range moved by a whole period
    # in the last settling fix and in the first evaluated one counts once in each
    start = max(fig["settling_fixes"], fig["lsq_settling_fixes"])
    assert 1 <= start < len(fix) - 1, fig
    moved = [dict(r, beacons=[dict(b) for b in r["beacons"]]) for r in fix]
    for k in (start - 1, start):
        b = next(b for b in moved[k]["beacons"] if b["distance_mm"] is not None)
        b["distance_mm"] += 2 * drive.HALF_PERIOD_MM
    fig2 = drive.evaluate(World(site, seed=7), path, moved, kf, served)
    assert (fig2["period_slips"], fig2["settling_period_slips"]) == \
        (fig["period_slips"] + 1, fig["settling_period_slips"] + 1)
