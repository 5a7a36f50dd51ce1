"""The tag on an emulated Cortex-M4F: MicroPython's qemu port built by firmware/qemu for
mps2-an386 (hard float, float32, the NUCLEO_G474RE's heap, usloc and the tag frozen in, a RAM
filesystem), run by qemu-system-arm at -icount shift=3 with the world server on its second
UART (board/m4board.py); deployed with the real mpremote (`usloc deploy`), read with pyserial,
against the desktop reference (CPython usloc) on exactly the frames the world served.

Needs qemu-system-arm and a MicroPython tree (MICROPY_DIR, else ../shared/third_party/
micropython beside the repository): without either, those tests are skipped and say why. The
image is built once per session (about a minute on 2 cores) into a temporary folder, or into
USLOC_FIRMWARE_BUILD/m4 if set (kept between runs: rebuilt only when a source is newer).

Float bounds: the board computes in float32 with floats in the object word
(MICROPY_OBJ_REPR_C: every float result rounded to float32, then its 2 lowest mantissa bits
replaced by the 2 above them), the reference in double. One such rounding is within 1/2 + 3
float32 units of the last place, 3.5 x 2^-23 < u = 2^-21 relative.
- a range is ranging.distance_mm(index_q8 / 256, ...): v(T, RH) * (t0 + i ts) * 1e-3 * scale +
  offset. i ts and t0 + i ts are exact (multiples of 1/64 below 2^15, 21 bits); the speed of
  sound takes 3 rounded constants, 2 products and 2 sums, then 1e-3 and scale (rounded) and 3
  more operations: at most 11 roundings of relative size u, so |d_board - d| <=
  11 u (|d| + |offset|); 16 u allows a unit in the last place more for the board's parsing
  of the site file and its printing of the record. (The DSP integers behind the ranges are
  compared exactly in test_dsp_integers_on_the_m4f_equal_the_reference.)
- a position: the distance errors through the solve's Jacobian (unit vectors from the
  beacons: |dp| <= ||J^-1||_2 sqrt(n) e_d), plus the solve's own rounding, bounded by 4x the
  difference between usloc.solve run on F30 scalars (every operation rounded as on the board)
  and in double, plus 64 u |p|."""
import math
import os
import subprocess

import numpy as np
import pytest

from usloc import radio, solve
from usloc import site as sitemod
from usloc_desktop.board import deploy as deploy_mod
from usloc_desktop.board import m4board, stream

import firmware_builds
from conftest import ROOT, started_boards
from test_board_e2e import read_records

U = 2.0 ** -21


def r30(v):
    """v rounded as the board stores a float: float32, its 2 lowest mantissa bits replaced by
    the 2 above them (MICROPY_OBJ_REPR_C's mp_obj_float_get)."""
    u = int(np.array([v], dtype=np.float32).view(np.uint32)[0]) & ~3
    u |= (u >> 2) & 3
    return float(np.array([u], dtype=np.uint32).view(np.float32)[0])


class F30(float):
    """A float whose every arithmetic result is rounded as on the board (r30): float32's
    +, -, *, / and sqrt are the double results rounded once (double holds them exactly enough)."""

    def __new__(cls, v):
        return float.__new__(cls, r30(float(v)))


def _f30_op(name):
    op = getattr(float, name)
    return lambda a, b: F30(op(float(a), float(b)))


for _name in ("__add__", "__radd__", "__sub__", "__rsub__", "__mul__", "__rmul__",
              "__truediv__", "__rtruediv__", "__pow__", "__rpow__"):
    setattr(F30, _name, _f30_op(_name))
F30.__neg__ = lambda a: F30(-float(a))
F30.__abs__ = lambda a: F30(abs(float(a)))


@pytest.fixture(scope="session")
def m4_build():
    """The folder of the emulated board's image, built once per session, started in the
    background when the tests were collected (tests/firmware_builds.py)."""
    return firmware_builds.result(firmware_builds.m4_image)


@pytest.fixture
def m4(m4_build):
    """launch(site, **kw) -> (board, server) on the emulated M4F; closed after."""
    yield from started_boards(lambda site, n, **kw: m4board.launch(site, build=m4_build, **kw))


def f30_locate(pts, dist, height):
    """usloc.solve with every input an F30 and the board's square root."""
    saved = solve.sqrt
    solve.sqrt = lambda v: F30(math.sqrt(v))
    try:
        return solve.locate([tuple(F30(c) for c in p) for p in pts], [F30(d) for d in dist],
                            "lsq", None if height is None else F30(height))
    finally:
        solve.sqrt = saved


def position_bound(pts, dist, fix, height, e_d):
    """The bound on a position (module docstring), in mm."""
    p = np.array([fix.x, fix.y, fix.z])
    rows = [(p - np.array(b)) / np.linalg.norm(p - np.array(b)) for b in pts]
    J = np.array(rows)
    if height is not None:
        J = J[:, :2]
    inv = np.linalg.pinv(J)
    prop = np.linalg.norm(inv, 2) * math.sqrt(len(pts)) * e_d
    g = f30_locate(pts, dist, height)
    own = max(abs(float(g.x) - fix.x), abs(float(g.y) - fix.y), abs(float(g.z) - fix.z))
    return prop + 4 * own + 64 * U * float(np.max(np.abs(p)))


def check_against_reference(site, served, fixes):
    """Every record against CPython usloc on the same frames; the worst (distance, position)
    error over its bound."""
    tracks = site.tracks()
    height = site.plane_z_mm if site.fix_height else None
    i = 0
    worst = [0.0, 0.0]
    for r in fixes:
        pts, dist = [], []
        for b in r["beacons"]:
            _t, pkt, _emitter, _xyz, frame = served[i]
            i += 1
            assert radio.decode(pkt)[1] == b["id"]
            a = tracks.detect(b["id"], frame)
            assert b["reason"] == ("ok" if a.ok else a.reason)
            if not a.ok:
                assert b["distance_mm"] is None
                continue
            d = site.distance_mm(b["id"], a.index)
            cal = site.calibration
            off = cal["offset_mm"] + cal["beacon_offset_mm"].get(b["id"], 0.0)
            e_d = 16 * U * (abs(d) + abs(off))
            err = abs(b["distance_mm"] - d)
            assert err <= e_d, (r["seq"], b, d, e_d)
            worst[0] = max(worst[0], err / e_d)
            pts.append(site.beacon(b["id"]).xyz())
            dist.append(d)
        tracks.keep_only([b["id"] for b in r["beacons"]], len(r["beacons"]))
        fix = solve.locate(pts, dist, "lsq", height)
        assert r["valid"] == fix.ok and r["reason"] == fix.reason
        if fix.ok:
            e_d = max(16 * U * (abs(d) + 1000.0) for d in dist)
            e_p = position_bound(pts, dist, fix, height, e_d)
            err = max(abs(r["x_mm"] - fix.x), abs(r["y_mm"] - fix.y), abs(r["z_mm"] - fix.z))
            assert err <= e_p, (r["seq"], err, e_p)
            worst[1] = max(worst[1], err / e_p)
    return i, worst


def test_100_fixes_on_the_emulated_m4f_equal_the_reference(m4, tmp_path):
    from usloc_desktop.cli.monitor import calibrated_site

    world_site = sitemod.preset("paper")
    board, server = m4(world_site, seed=3)
    # the board's own architecture: Thumb-2 with single-precision floats, .mpy v6.3
    assert deploy_mod.board_arch(board.device) == ("armv7emsp", 6, 3)
    path = str(tmp_path / "site.json")
    calibrated_site(world_site, 4, path)
    site = sitemod.load(path)
    logs = []
    # period_from "track": each range's period from its carrier track alone, as the reference
    # below picks it (the filter's prediction runs on the board's own clock)
    deploy_mod.deploy(board.device, path, tag_options={"fixes": 100, "period_from": "track"},
                      log=logs.append, start=False)
    assert logs[0].startswith("deploy: usloc and the tag are frozen")  # site.json, tag.json only
    got, parser = read_records(board.device, 100, start=True, timeout_s=240)
    fixes = [r for r in got if r["type"] == "fix"]
    assert [r["seq"] for r in fixes] == list(range(100))
    assert parser.bad_checksum == 0
    used, worst = check_against_reference(site, server.served, fixes)
    assert used == 300 == len(server.served)
    assert worst[0] <= 1 and worst[1] <= 1
    assert sum(r["valid"] for r in fixes) >= 95
    # the board's own clock: 3 captures of t0 + 2700 x 4 us = 13 744 us, then the tail
    t = [s[0] for s in server.served[:4]]
    assert all(13744 <= b - a <= 13744 + 400 for a, b in zip(t[:2], t[1:3])), t
    period_ms = (fixes[-1]["t_ms"] - fixes[1]["t_ms"]) / 98.0
    assert 41.2 < period_ms < 80, period_ms


def test_the_budget_on_the_emulated_m4f(m4_build):
    from usloc_desktop.bench import m4 as bench_m4

    m = bench_m4.measure(fixes=10, build=m4_build)
    f = bench_m4.figures(m)
    assert m["platform"] == "qemu" and m["mpy_arch"] == 7  # armv7emsp
    assert m["heap_total"] == 114240  # the NUCLEO_G474RE's GC pool (firmware/README.md)
    # usloc.dsp's two costliest kernels are the firmware's C ones (firmware/dspc); every other
    # is viper, native Thumb-2 code (Thumb-1 has no such encodings)
    assert m["dsp_c_kernels"] == ["_sliding", "_stats"]
    n, wide = m["viper_kernels"]
    assert n == 8 and wide >= 1, m["viper_kernels"]
    assert 5 <= f["m4_insn_per_viper_loop_iteration"] <= 60  # bytecode takes hundreds
    assert m["detect_alloc"] == 0 and m["tracks_detect_alloc"] == 0
    assert m["solve_alloc"] == 0  # the tag's usloc.solve.Solver (floats in the object word)
    # a steady fix allocates nothing (the records written as write(buf, 0, n): no view made)
    assert f["m4_heap_alloc_bytes_per_fix"] == 0
    # 2700 samples of sliding DFT (C) and refinement (viper): ~310 k instructions (~740 k with
    # the viper sliding DFT, the figure)
    assert 100 < f["m4_kinsn_per_detect"] < 600
    assert 0 < f["m4_kinsn_per_solve"] < 3000
    # the captures alone are 41.232 ms: Tag.run's pipeline keeps the CPU's work within them
    assert 41.232 < f["m4_fix_period_ms"] <= 42.0
    assert f["m4_kinsn_per_fix"] > 3 * f["m4_kinsn_per_tracks_detect"]
    assert f["m4_heap_free_min_bytes"] >= 16384
    # the allocator never had to collect within a fix, and Tag.collect only looked (the heap
    # stays over its COLLECT_BELOW for hundreds of fixes)
    assert m["auto_collections"] == 0 and f["m4_gc_collections_per_100_fixes"] == 0
    state, captured, captures, overruns, dma_errors, timeouts = m["adccap_status"]
    assert (state, captured, overruns, dma_errors, timeouts) == (2, 2700, 0, 0, 0)
    assert captures == 3 * (10 + 3 * 10 + 1)


def test_no_qemu_or_no_tree_is_one_clear_line(monkeypatch, tmp_path, capsys):
    from usloc_desktop import cli

    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(m4board.M4Error, match=r"^qemu-system-arm is not installed \(Debian: "):
        m4board.qemu()
    monkeypatch.undo()
    monkeypatch.setenv("MICROPY_DIR", str(tmp_path / "nothing"))
    with pytest.raises(m4board.M4Error, match="^no MicroPython tree at .*nothing: git clone"):
        m4board.ensure_image(str(tmp_path / "out"))
    monkeypatch.setenv("USLOC_FIRMWARE_BUILD", str(tmp_path / "fw"))
    assert cli.main(["vboard", "--board", "m4"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and "no MicroPython tree" in err


def test_the_build_script_says_what_is_missing(tmp_path):
    build = os.path.join(ROOT, "firmware", "qemu", "build.sh")
    fake = tmp_path / "mp"
    (fake / "py").mkdir(parents=True)
    p = subprocess.run([build, str(fake), str(tmp_path / "out")], capture_output=True, text=True)
    assert p.returncode == 1 and p.stdout == ""
    assert p.stderr.startswith("m4: MICROPY_DIR=%s is not a complete MicroPython tree: "
                               "py/mkrules.mk is missing" % fake)


def test_the_tag_on_the_m4f_survives_its_world_going_away(m4):
    from usloc_desktop.twin.world import World
    from usloc_desktop.board.world_server import Trajectory, WorldServer

    site = sitemod.preset("paper")
    board, server = m4(site, seed=11, keep_log=False)
    deploy_mod.deploy(board.device, tag_options={}, log=lambda *_: None, start=False)
    parser = stream.StreamParser()
    got, _ = read_records(board.device, 3, parser=parser, start=True, timeout_s=120)
    assert sum(r["type"] == "fix" for r in got) >= 3
    server.close()
    # as a board whose ADC gets nothing: every capture times out (1 s of silence on the link),
    # each range is no_frame, the fix invalid, and the tag says it lost its track
    got, _ = read_records(board.device, 4, kinds=("fix",), timeout_s=150, parser=parser)
    lost = [r for r in got if r["type"] == "fix" and not r["valid"]]
    assert len(lost) >= 3 and all(r["reason"] == "count" for r in lost), got
    assert all(b["reason"] == "no_frame" for r in lost[1:] for b in r["beacons"]), lost
    assert any(r["type"] == "notice" and r["level"] == "WARN"
               and r["message"].startswith("track lost after 2 invalid fixes") for r in got), got
    again = WorldServer(site, World(site, seed=11), Trajectory.around(site), port=server.port,
                        keep_log=False)
    try:
        got, _ = read_records(board.device, 3, timeout_s=120, parser=parser)
        assert sum(r["type"] == "fix" and r["valid"] for r in got) >= 1  # reconnected
        assert board.proc.poll() is None
    finally:
        again.close()


DSP_PROBE = """import gc
from usloc import dsp
from usloc import site as sitemod
FIELDS = ("peak", "index_q8", "coarse_q8", "fine_q8", "peak2", "floor2", "snr2_q8", "shift",
          "dc_q8", "code")
site = sitemod.preset("paper")
det = dsp.Detector(refine="edge_phase")
tracks = site.tracks()
buf = bytearray(2700)
with open("frames.bin", "rb") as f:
    k = 0
    while f.readinto(buf) == 2700:
        gc.collect()
        a = det.detect(buf)
        print("D", k, " ".join(str(getattr(a, n)) for n in FIELDS))
        c = 0
        for v in det.mag2:
            c = (c * 31 + v) & 0x3FFFFFFF
        print("M", k, c)
        t = tracks.detect(1 + k % 3, buf)
        print("T", k, " ".join(str(getattr(t, n)) for n in FIELDS))
        k += 1
"""


def test_dsp_integers_on_the_m4f_equal_the_reference(m4, tmp_path):
    """Frames of the twin (bursts at several ranges and SNRs, and one with no burst) copied to
    the board's RAM filesystem with mpremote; every integer of detect and of Tracks.detect
    equal to CPython's on the same bytes."""
    from usloc_desktop.twin.world import World

    site = sitemod.preset("paper")
    world = World(site, seed=5)
    frames = [bytes(world.frame(1 + k % 3, (300.0 + 97 * k, 200.0 + 61 * k, 2720.0)))
              for k in range(11)]
    frames.append(bytes([128]) * 2700)
    (tmp_path / "frames.bin").write_bytes(b"".join(frames))
    (tmp_path / "probe.py").write_text(DSP_PROBE)
    board, _server = m4(site, seed=5, keep_log=False)
    mpremote = deploy_mod.tool("mpremote")
    subprocess.run([mpremote, "connect", board.device, "fs", "cp", "frames.bin", ":frames.bin"],
                   cwd=str(tmp_path), check=True, capture_output=True, timeout=120)
    p = subprocess.run([mpremote, "connect", board.device, "run", "probe.py"], cwd=str(tmp_path),
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-500:]
    got = [ln.split() for ln in p.stdout.splitlines() if ln[:2] in ("D ", "M ", "T ")]
    from usloc import dsp

    fields = ("peak", "index_q8", "coarse_q8", "fine_q8", "peak2", "floor2", "snr2_q8", "shift",
              "dc_q8", "code")
    det = dsp.Detector(refine="edge_phase")
    tracks = site.tracks()
    want = []
    for k, fr in enumerate(frames):
        a = det.detect(fr)
        want.append(["D", str(k)] + [str(getattr(a, n)) for n in fields])
        c = 0
        for v in det.mag2:  # every window's magnitude: the board's C kernels (firmware/dspc)
            c = (c * 31 + v) & 0x3FFFFFFF
        want.append(["M", str(k), str(c)])
        t = tracks.detect(1 + k % 3, fr)
        want.append(["T", str(k)] + [str(getattr(t, n)) for n in fields])
    assert got == want
    assert len(got) == 3 * len(frames)
    codes = [int(w[-1]) for w in want if w[0] == "D"]
    assert codes.count(dsp.ARRIVAL_OK) >= 8 and codes[-1] != dsp.ARRIVAL_OK


# a strip of eight beacons 1.8 m apart (Figure 1 of the paper, twice as long): 3-5 cover each
# point, so the tag searches every triple of them for the best-conditioned
STRIP = [(0, 0), (1800, 0), (3600, 0), (5400, 0), (900, 1500), (2700, 1500), (4500, 1500),
         (6300, 1500)]
CHOICE_PROBE = """import gc
import tag
from usloc import site as sitemod

class HW:
    def now_us(self):
        return 0

site = sitemod.from_dict({"beacons": [{"id": k + 1, "x_mm": x, "y_mm": y}
                                      for k, (x, y) in enumerate(%r)], "plane_z_mm": 2720})
t = tag.Tag(site, HW(), None, dict(tag.DEFAULTS))
path = [(300.0 + 60.0 * k, 500.0 + 400.0 * (k %% 3), 2720.0) for k in range(100)]
for p in path:
    t.last = p
    t.choose(t.ids)
seen = []
for p in path:
    t.last = p
    t.choose(t.ids)
    seen.append(t.ids[0] * 100 + t.ids[1] * 10 + t.ids[2])
gc.collect()
a = gc.mem_alloc()
for p in path:
    t.last = p
    t.choose(t.ids)
print("C", gc.mem_alloc() - a, " ".join(str(v) for v in seen))
""" % STRIP


def test_choosing_among_many_beacons_allocates_nothing_on_the_m4f(m4, tmp_path):
    """The tag's beacon choice on a site of eight (every triple of the 3-5 covering beacons
    searched, the current three kept within KEEP_FRACTION): 0 bytes a choice on the board's
    32-bit heap, and the same beacons as CPython chooses."""
    import sys

    from usloc import _mp

    (tmp_path / "probe.py").write_text(CHOICE_PROBE)
    board, _server = m4(sitemod.preset("paper"), seed=5, keep_log=False)
    p = subprocess.run([deploy_mod.tool("mpremote"), "connect", board.device, "run", "probe.py"],
                       cwd=str(tmp_path), capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-500:]
    [line] = [ln.split() for ln in p.stdout.splitlines() if ln.startswith("C ")]
    sys.modules.setdefault("micropython", _mp.micropython)
    sys.path.insert(0, os.path.join(ROOT, "device"))
    try:
        import tag
    finally:
        sys.path.pop(0)
    site = sitemod.from_dict({"beacons": [{"id": k + 1, "x_mm": x, "y_mm": y}
                                          for k, (x, y) in enumerate(STRIP)], "plane_z_mm": 2720})

    class HW:
        def now_us(self):
            return 0

    t = tag.Tag(site, HW(), None, dict(tag.DEFAULTS))
    path = [(300.0 + 60.0 * k, 500.0 + 400.0 * (k % 3), 2720.0) for k in range(100)]
    want = []
    for rnd in range(2):
        for q in path:
            t.last = q
            t.choose(t.ids)
            if rnd:
                want.append(str(t.ids[0] * 100 + t.ids[1] * 10 + t.ids[2]))
    assert line[2:] == want and len(set(want)) >= 4  # the strip's triangles handed over
    assert int(line[1]) == 0


PICK_PROBE = """import gc
from usloc import track

PER = 1600
trk = track.Track(PER, 560)
for k in range(40):
    trk.step(True, 300000 %% PER, 300000 - 560 + (k %% 5 - 2) * 200)
vs = %r
picks = [0] * 60
a = 0  # a new global grows the module's dict: not in the measurement
gc.collect()
a = gc.mem_alloc()
for k in range(60):
    picks[k] = trk.step(True, 300000 %% PER, 300000 - 560 + (k %% 7 - 3) * 150,
                        300000 + (k %% 3 - 1) * 1000, vs[k %% 6])
print("P", gc.mem_alloc() - a, " ".join(str(i) for i in picks))
"""
# the outside prediction's variance (samples x 256)^2 as the tag hands it: 0 to its cap of
# 700 mm^2 (device/tag.py PICK_HANDED_MM2, ~186 (samples x 256) a mm)
PICK_VARS = (0, 100000, 1000000, 4200000, 10000000, 24400000)


def test_weighing_a_wide_outside_prediction_allocates_nothing_on_the_m4f(m4, tmp_path):
    """usloc.track weighs the tag's handed variance up to its cap in 31-bit small ints: a locked
    track's steps allocate nothing on the board's heap, and pick as CPython does."""
    from usloc import track

    (tmp_path / "probe.py").write_text(PICK_PROBE % (PICK_VARS,))
    board, _server = m4(sitemod.preset("paper"), seed=5, keep_log=False)
    p = subprocess.run([deploy_mod.tool("mpremote"), "connect", board.device, "run", "probe.py"],
                       cwd=str(tmp_path), capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-500:]
    [line] = [ln.split() for ln in p.stdout.splitlines() if ln.startswith("P ")]
    per = 1600
    trk = track.Track(per, 560)
    for k in range(40):
        trk.step(True, 300000 % per, 300000 - 560 + (k % 5 - 2) * 200)
    want = [str(trk.step(True, 300000 % per, 300000 - 560 + (k % 7 - 3) * 150,
                         300000 + (k % 3 - 1) * 1000, PICK_VARS[k % 6])) for k in range(60)]
    assert line[2:] == want and len(set(want)) >= 2
    assert int(line[1]) == 0


def test_the_main_job_runs_on_the_emulated_m4f(m4_build, monkeypatch, tmp_path, capsys):
    # usloc monitor --board m4: the emulated board started, the site calibrated in the twin and
    # deployed, its fixes logged; everything closed after
    import json

    from usloc_desktop import cli

    monkeypatch.setattr(m4board, "build_dir", lambda: m4_build)
    started = []
    real = m4board.launch

    def launch(*a, **kw):
        started.append(real(*a, **kw))
        return started[-1]

    monkeypatch.setattr(m4board, "launch", launch)
    log = tmp_path / "log.jsonl"
    code = cli.main(["monitor", "--board", "m4", "--no-plot", "--quiet", "--count", "20",
                     "--log", str(log)])
    assert code == 0, capsys.readouterr().err
    recs = [json.loads(line) for line in log.read_text().splitlines()]
    fixes = [r for r in recs if r["type"] == "fix"]
    assert len(fixes) == 20 and sum(r["valid"] for r in fixes) >= 15
    [(board, server)] = started
    assert board.proc.poll() is not None and not server._thread.is_alive()
