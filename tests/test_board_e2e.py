"""The tag end to end on a virtual board: the real MicroPython unix port on a pseudo-terminal,
deployed with the real mpremote and mpy-cross, read with pyserial, against the desktop reference
(CPython usloc) on exactly the frames the world served."""
import json
import os
import select
import sys
import threading
import time

import pytest
import serial

from usloc import radio, solve
from usloc import site as sitemod
from usloc_desktop.board import deploy as deploy_mod
from usloc_desktop.board import stream
from usloc_desktop.board.vboard import launch

from conftest import started_boards


def read_records(port, count, kinds=("fix",), timeout_s=30.0, parser=None, start=False):
    """Records of the given kinds from the port until `count` of them, or the timeout.
    start=True: the app is started once the port is open (pyserial's open flushes what came
    before it, so a tag started first could lose its first records)."""
    parser = parser or stream.StreamParser()
    got = []
    end = time.monotonic() + timeout_s
    with serial.Serial(port, 115200, timeout=0.2) as s:
        if start:
            deploy_mod.start_app(port)
        while time.monotonic() < end and sum(r["type"] in kinds for r in got) < count:
            got += parser.feed(s.read(4096))
    return got, parser


@pytest.fixture
def vboard(tmp_path):
    """launch(site, **kw) -> (board, server), each in a folder of its own; closed after."""
    yield from started_boards(lambda site, n, **kw: launch(site, str(tmp_path / ("board%d" % n)),
                                                           **kw))


def test_world_server_close_ends_its_threads_and_connections():
    import socket

    from usloc_desktop.twin.world import World
    from usloc_desktop.board.world_server import REQUEST, Trajectory, WorldServer

    site = sitemod.preset("paper")
    server = WorldServer(site, World(site, seed=0), Trajectory.around(site))
    host, port = server.address.split(":")
    c = socket.create_connection((host, int(port)), timeout=5)
    pkt = bytearray(radio.PAYLOAD_BYTES)
    radio.encode_into(pkt, site.network, 1, 0)
    c.sendall(REQUEST.pack(bytes(pkt), 0))
    frame = b""
    while len(frame) < site.capture["n_samples"]:
        frame += c.recv(65536)
    assert len(frame) == site.capture["n_samples"]
    server.close()
    assert not server._thread.is_alive()
    assert c.recv(1) == b""  # the live connection was closed, not left to a daemon thread
    c.close()
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection((host, int(port)), timeout=5)


def test_output_that_does_not_fit_the_port_is_counted_as_dropped(tmp_path):
    from usloc_desktop.board.vboard import VirtualBoard

    board = VirtualBoard(str(tmp_path / "b"))  # the port only: nobody reads it
    try:
        data = bytes(1 << 20)  # far more than a pty holds: written in part
        board._to_host(data)
        os.set_blocking(board._port_fd, False)
        received = 0
        while True:
            try:
                received += len(os.read(board._port_fd, 1 << 16))
            except BlockingIOError:
                break
        assert 0 < received < len(data) and board.dropped == len(data) - received
    finally:
        board.unplug()


def fake_interpreter(tmp_path, body):
    """An executable the board runs instead of MicroPython (its arguments ignored): body is
    Python, run with the console as stdin/stdout."""
    path = tmp_path / "fake-micropython"
    path.write_text("#!%s\nimport os, sys, time\n%s" % (sys.executable, body))
    path.chmod(0o755)
    return str(path)


def read_until(fd, want, timeout_s):
    got = b""
    end = time.monotonic() + timeout_s
    while want not in got and time.monotonic() < end:
        if select.select([fd], [], [], 0.1)[0]:
            got += os.read(fd, 65536)
    return got


def test_a_raw_prompt_that_never_comes_is_asked_twice_then_the_board_is_heard(tmp_path):
    from usloc_desktop.board.vboard import RAW_PROMPT, RAW_PROMPT_WAIT_S, VirtualBoard

    # first run: the raw REPL, ended by Ctrl-D (a raw soft reset); every later run: a console
    # that never enters the raw REPL, saying every 0.1 s what it was sent
    fake = fake_interpreter(tmp_path, r"""
if not os.path.exists("ran"):
    open("ran", "w").close()
    os.write(1, b"raw REPL; CTRL-B to exit\r\n>")
    while os.read(0, 1) != b"\x04":
        pass
    sys.exit(0)
os.write(1, b"MicroPython fake\r\n>>> ")
os.set_blocking(0, False)
heard = b""
for _ in range(150):
    time.sleep(0.1)
    try:
        heard += os.read(0, 100)
    except BlockingIOError:
        pass
    os.write(1, b"heard %r\r\n" % heard)
""")
    board = VirtualBoard(str(tmp_path / "b"), micropython=fake).start(run_main=False)
    try:
        fd = os.open(board.device, os.O_RDWR | os.O_NOCTTY)
        assert read_until(fd, b">", 5).endswith(RAW_PROMPT + b">")
        os.write(fd, b"\x04")
        t0 = time.monotonic()
        got = read_until(fd, b"MicroPython fake", 15)
        waited = time.monotonic() - t0
        got += read_until(fd, b"never", 1.5)
        # the banner held while the raw prompt was asked for twice, RAW_PROMPT_WAIT_S each;
        # then it and what came after go through, and nothing is asked any more
        assert got.startswith(b"MPY: soft reboot\r\nMicroPython fake") and \
            waited > 2 * RAW_PROMPT_WAIT_S - 0.5, (waited, got)
        assert b"heard b'\\r\\x01\\r\\x01'" in got and b"\\x01\\r\\x01\\r" not in got, got
        assert board.resets == 1 and board.faults == 0
        os.close(fd)
    finally:
        board.close()


def test_a_console_that_reads_nothing_while_it_talks_does_not_stall_the_relay(tmp_path):
    from usloc_desktop.board.vboard import VirtualBoard

    # the interpreter writes 1 MiB before it reads its input; the host meanwhile sends 64 KiB,
    # far more than a console's input holds: a relay blocked on the console's input would
    # never read the interpreter's output again, and the board would never be heard
    fake = fake_interpreter(tmp_path, r"""
for _ in range(256):
    os.write(1, bytes(4096))
n = 0
while n < 65536:
    n += len(os.read(0, 65536))
os.write(1, b"read %d\r\n" % n)
time.sleep(10)
""")
    board = VirtualBoard(str(tmp_path / "b"), micropython=fake).start(run_main=False)
    try:
        fd = os.open(board.device, os.O_RDWR | os.O_NOCTTY)
        sender = threading.Thread(target=os.write, args=(fd, b"a" * 65536))
        sender.start()  # the host's write stalls until the console took the bytes, as over USB
        got = read_until(fd, b"read 65536\r\n", 30)
        sender.join(timeout=10)
        assert got.endswith(b"read 65536\r\n"), board.status()
        assert len(got) + board.dropped == (1 << 20) + 12
        assert board.faults == 0 and "relay running" in board.status()
        os.close(fd)
    finally:
        board.close()


def test_an_interpreter_that_cannot_start_again_is_said_and_the_board_comes_back(tmp_path):
    from usloc_desktop.board.vboard import VirtualBoard

    fake = fake_interpreter(tmp_path, r"""
os.write(1, b"up\r\n")
os.read(0, 1)
""")  # ends at the first byte it is sent
    board = VirtualBoard(str(tmp_path / "b"), micropython=fake).start(run_main=False)
    try:
        fd = os.open(board.device, os.O_RDWR | os.O_NOCTTY)
        assert read_until(fd, b"up\r\n", 5) == b"up\r\n"
        board.micropython = str(tmp_path / "gone")  # the next start fails
        os.write(fd, b"q")
        end = time.monotonic() + 10
        while board.faults < 2 and time.monotonic() < end:
            time.sleep(0.1)
        said = board.status()
        assert board.faults >= 2 and "FileNotFoundError" in said and "relay running" in said
        board.micropython = fake  # tried again every 0.5 s: up again
        assert read_until(fd, b"up\r\n", 5) == b"up\r\n", board.status()
        os.close(fd)
    finally:
        board.close()


def reference(site, served, recs):
    """CPython usloc on the served frames, grouped fix by fix as the records say."""
    tracks = site.tracks()  # as the tag: each beacon tracked, with its own phase offset
    height = site.plane_z_mm if site.fix_height else None
    out = []
    i = 0
    for r in recs:
        beacons = []
        pts, dist = [], []
        settled = True
        for b in r["beacons"]:
            _t, pkt, _emitter, _xyz, frame = served[i]
            i += 1
            assert radio.decode(pkt)[1] == b["id"]
            a = tracks.detect(b["id"], frame)
            if a.ok:
                settled = settled and tracks.settled
                d = site.distance_mm(b["id"], a.index)
                pts.append(site.beacon(b["id"]).xyz())
                dist.append(d)
                beacons.append((b["id"], d, "ok"))
            else:
                beacons.append((b["id"], None, a.reason))
        ids = [b["id"] for b in r["beacons"]]
        tracks.keep_only(ids, len(ids))
        fix = solve.locate(pts, dist, "lsq", height)
        out.append((fix, beacons, settled and fix.ok))
    return out, i


def test_100_fixes_equal_the_desktop_reference_and_the_true_positions(vboard, tmp_path):
    import math
    import statistics

    from usloc_desktop.cli.monitor import calibrated_site

    world_site = sitemod.preset("paper")
    board, server = vboard(world_site, seed=3)
    assert deploy_mod.board_arch(board.device) == ("x64", 6, 3)
    assert deploy_mod.mpy_cross_version() == (6, 3)
    # as usloc monitor does: the site calibrated in the twin (another seed), then deployed
    path = str(tmp_path / "site.json")
    calibrated_site(world_site, 4, path)
    site = sitemod.load(path)
    # period_from "track": the reference below picks each period from the carrier track alone
    # (the filter's handover is checked against the CPython tag in test_drive.py)
    deploy_mod.deploy(board.device, path, tag_options={"fixes": 100, "period_from": "track"},
                      log=lambda *_: None, start=False)
    got, parser = read_records(board.device, 100, start=True)
    fixes = [r for r in got if r["type"] == "fix"]
    assert [r["seq"] for r in fixes] == list(range(100))
    assert parser.bad_checksum == 0 and board.dropped == 0
    ref, used = reference(site, server.served, fixes)
    assert used == 300  # 3 beacons a fix, every frame served was used by exactly one record
    for r, (fix, beacons, settled) in zip(fixes, ref):
        assert r["valid"] == fix.ok and r["reason"] == fix.reason and r["settled"] == settled
        for got_b, (bid, d, reason) in zip(r["beacons"], beacons):
            assert got_b["id"] == bid and got_b["reason"] == reason
            if d is not None:
                assert abs(got_b["distance_mm"] - d) <= 1e-6
        assert abs(r["x_mm"] - fix.x) <= 1e-6 and abs(r["y_mm"] - fix.y) <= 1e-6
        assert abs(r["z_mm"] - fix.z) <= 1e-6
    assert sum(r["valid"] for r in fixes) >= 95
    # each track settles after its first arrivals (5 at >= 35 dB, ~20 at the beam edges)
    assert not fixes[0]["settled"] and sum(r["settled"] for r in fixes) >= 70
    # against the world's truth: the robot's position at the fix's three triggers, averaged
    xy, z = [], []
    for k, r in enumerate(fixes):
        if r["valid"]:
            true = [sum(s[3][a] for s in server.served[3 * k:3 * k + 3]) / 3 for a in range(3)]
            xy.append(math.hypot(r["x_mm"] - true[0], r["y_mm"] - true[1]))
            z.append(abs(r["z_mm"] - true[2]))
    # the twin's calibrated pipeline: median xy 4.4 mm, z 0.9 mm, worst xy 21 mm (seed 3); an
    # uncalibrated site would put z ~170 mm off
    assert statistics.median(xy) < 20 and statistics.median(z) < 20 and max(xy) < 60, (xy, z)
    # the schedule: 3 slots of t0 + 2700 * 4 us = 13744 us per fix
    assert [s[0] for s in server.served[:4]] == [0, 13744, 27488, 41232]
    assert fixes[1]["t_ms"] == 41


def test_marvelmind_stream_from_the_board(vboard):
    site = sitemod.preset("paper")
    board, server = vboard(site, seed=4)
    deploy_mod.deploy(board.device, tag_options={"fixes": 10, "output": "both"},
                      log=lambda *_: None, start=False)
    got, parser = read_records(board.device, 10, kinds=("mm_distances",), start=True)
    fixes = [r for r in got if r["type"] == "fix"]
    pos = [r for r in got if r["type"] == "mm_position"]
    dist = [r for r in got if r["type"] == "mm_distances"]
    assert [f["seq"] for f in fixes] == list(range(10))
    assert len(pos) == len(dist) == 10 and parser.bad_checksum == 0
    for f, p, d in zip(fixes, pos, dist):
        assert (p["t_ms"], p["valid"], p["address"]) == (f["t_ms"], f["valid"], 99)
        assert all(abs(p[a] - f[a]) <= 0.5 for a in ("x_mm", "y_mm", "z_mm"))
        assert [(b["id"], b["distance_mm"]) for b in d["beacons"]] == \
            [(b["id"], int(b["distance_mm"] + 0.5)) for b in f["beacons"]]


def test_silent_and_unknown_beacons_are_reported_and_left_out(vboard, tmp_path):
    world_site = sitemod.from_dict({"beacons": [
        {"id": 1, "x_mm": 0, "y_mm": 0}, {"id": 2, "x_mm": 1800, "y_mm": 0},
        {"id": 3, "x_mm": 900, "y_mm": 1500}, {"id": 4, "x_mm": 900, "y_mm": -1500}],
        "plane_z_mm": 2720})
    board_site = world_site.to_dict()
    # a beacon the board's site names that the world does not have
    board_site["beacons"].append({"id": 9, "x_mm": 2700, "y_mm": 1500, "z_mm": 0})
    path = tmp_path / "site.json"
    path.write_text(json.dumps(board_site))
    board, server = vboard(world_site, seed=5, silent=[4])  # beacon 4 exists but never answers
    deploy_mod.deploy(board.device, str(path), tag_options={"fixes": 20}, log=lambda *_: None,
                      start=False)
    got, _ = read_records(board.device, 20, start=True)
    fixes = [r for r in got if r["type"] == "fix"]
    notes = [r["message"] for r in got if r["type"] == "notice"]
    assert len(fixes) == 20
    # the cold-start scan triggers all five; 4 and 9 give no arrival, the fix is still valid
    assert [(b["id"], b["reason"]) for b in fixes[0]["beacons"]] == \
        [(1, "ok"), (2, "ok"), (3, "ok"), (4, "low_snr"), (9, "low_snr")]
    assert fixes[0]["valid"]
    # 4 covers the robot and is silent: left out; 9's beam does not reach it: silent as expected
    assert "scan: 3 of 5 answered; left out: 4" in notes
    for f in fixes[1:]:
        assert sorted(b["id"] for b in f["beacons"]) == [1, 2, 3] and f["valid"]


def test_a_site_file_that_does_not_parse_is_reported_and_the_tag_keeps_trying(vboard):
    import subprocess

    board, _ = vboard(sitemod.preset("paper"), seed=6)
    deploy_mod.deploy(board.device, tag_options={"fixes": 5}, log=lambda *_: None, start=False)
    bad = os.path.join(board.fs_dir, "site.json")
    with open(bad, "w") as f:
        f.write('{"beacons": [{"id": 1, "x_mm": 0}')  # torn file
    got, _ = read_records(board.device, 2, kinds=("notice",), timeout_s=10, start=True)
    errors = [r["message"] for r in got if r["type"] == "notice" and r["level"] == "ERROR"]
    # reported once a second
    assert len(errors) >= 2 and all("site.json: not valid JSON" in m for m in errors)
    # a good file arrives (mpremote, while the tag waits): the tag picks it up and measures
    good = sitemod.preset("paper").to_dict()
    with open(bad + ".new", "w") as f:
        json.dump(good, f)
    os.replace(bad + ".new", bad)
    got, _ = read_records(board.device, 5, timeout_s=15)
    assert sum(r["type"] == "fix" for r in got) == 5
    r = subprocess.run([deploy_mod.tool("mpremote"), "connect", board.device, "exec",
                        "print(1+1)"], capture_output=True, timeout=30)
    assert r.stdout.strip() == b"2"


def test_a_mistyped_or_partial_tag_json_is_reported_and_the_tag_runs(vboard):
    board, _ = vboard(sitemod.preset("paper"), seed=10)
    # "fixes" a str, not an int
    deploy_mod.deploy(board.device, tag_options={"fixes": "5"}, log=lambda *_: None, start=False)
    got, _ = read_records(board.device, 3, start=True)
    errors = [r["message"] for r in got if r["type"] == "notice" and r["level"] == "ERROR"]
    assert errors == ["tag.json: fixes: expected int; using the defaults"]
    assert sum(r["type"] == "fix" for r in got) >= 3  # the defaults: fixes for ever
    # a partial "board" is merged into the pins' defaults: the pins it leaves out keep theirs
    with open(os.path.join(board.fs_dir, "tag.json"), "w") as f:
        json.dump({"site": "site.json", "fixes": 3, "board": {"cs": "PA4"}}, f)
    out = deploy_mod.mpremote(board.device, "exec",
                              "import tag; c = tag.load_config('tag.json', print); "
                              "print(sorted(c['board'].items()), c['fixes'])", timeout=30)
    assert out.strip() == "[('adc', 'PA0'), ('ce', 'PC7'), ('cs', 'PA4'), ('spi', 1)] 3", out


def test_the_tag_survives_its_world_going_away_and_resumes(vboard):
    from usloc_desktop.twin.world import World
    from usloc_desktop.board.world_server import Trajectory, WorldServer

    site = sitemod.preset("paper")
    board, server = vboard(site, seed=11)
    deploy_mod.deploy(board.device, tag_options={"realtime": True}, log=lambda *_: None)
    parser = stream.StreamParser()
    got, _ = read_records(board.device, 3, parser=parser)
    proc, resets = board.proc, board.resets
    server.close()  # the radio and ADC are gone: fixes fail, and so does hw.recover()
    got, _ = read_records(board.device, 2, kinds=("notice",), timeout_s=15, parser=parser)
    errors = [r["message"] for r in got if r["type"] == "notice" and r["level"] == "ERROR"]
    assert any(m.startswith("hardware: ") and m.endswith("; retrying") for m in errors), errors
    again = WorldServer(site, World(site, seed=11), Trajectory.around(site), port=server.port,
                        keep_log=False)
    try:
        got, _ = read_records(board.device, 3, timeout_s=15, parser=parser)
        assert sum(r["type"] == "fix" for r in got) >= 3  # reconnected by itself
        assert board.proc is proc and proc.poll() is None and board.resets == resets  # no crash
    finally:
        again.close()


def test_hand_over_between_triangles(vboard):
    from usloc import coverage
    from usloc_desktop.board.world_server import Trajectory

    # Figure 1 of the paper: a strip of triangles; the robot drives along it and back
    site = sitemod.from_dict({"beacons": [
        {"id": 1, "x_mm": 0, "y_mm": 0}, {"id": 2, "x_mm": 1800, "y_mm": 0},
        {"id": 3, "x_mm": 3600, "y_mm": 0}, {"id": 4, "x_mm": 900, "y_mm": 1500},
        {"id": 5, "x_mm": 2700, "y_mm": 1500}], "plane_z_mm": 2720})
    path = Trajectory([(600, 500), (3000, 500)], 2720, speed_mm_s=1200)
    board, _ = vboard(site, seed=9, trajectory=path)
    deploy_mod.deploy(board.device, _write_site(board, site), tag_options={"fixes": 60},
                      log=lambda *_: None, start=False)
    got, _ = read_records(board.device, 60, start=True)
    fixes = [r for r in got if r["type"] == "fix"]
    assert len(fixes) == 60 and all(f["valid"] for f in fixes)
    sets = [tuple(sorted(b["id"] for b in f["beacons"])) for f in fixes[1:]]
    assert (1, 2, 4) in sets and (2, 3, 5) in sets  # one triangle at each end of the strip
    # every beacon chosen covers the fix its choice saw: the one before a scan's successor,
    # else (Tag.run pipelines: chosen when the previous fix's captures were in) the one before
    for k in range(1, len(fixes)):
        prev = fixes[k - 1 if k == 1 else k - 2]
        p = (prev["x_mm"], prev["y_mm"], prev["z_mm"])
        assert all(coverage.covers(site.beacon(b["id"]).xyz(), p) for b in fixes[k]["beacons"])


def _write_site(board, site):
    path = board.fs_dir + ".site.json"
    with open(path, "w") as f:
        json.dump(site.to_dict(), f)
    return path


def test_mip_installs_the_app_from_package_json(vboard):
    import subprocess

    from conftest import ROOT

    with open(os.path.join(ROOT, "package.json")) as f:
        urls = json.load(f)["urls"]
    shared, device = os.path.join(ROOT, "shared", "usloc"), os.path.join(ROOT, "device")
    board_files = sorted(["shared/usloc/" + n for n in os.listdir(shared) if n.endswith(".py")]
                         + ["device/" + n for n in os.listdir(device)
                            if n.endswith(".py") and n != "main.py"])
    assert sorted(src for _, src in urls) == board_files  # package.json lists every board module
    board, _ = vboard(sitemod.preset("paper"))
    mp = deploy_mod.tool("mpremote")
    r = subprocess.run([mp, "connect", board.device, "mip", "install", "--target", "lib",
                        os.path.join(ROOT, "package.json")], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([mp, "connect", board.device, "exec",
                        "import tag, usloc.records as r; print(tag.period_us({'t0_us': 2944.0, "
                        "'n_samples': 2700, 'ts_us': 4.0}), r.crc16_modbus(b'123456789'))"],
                       capture_output=True, text=True, timeout=30)
    assert r.stdout.split() == ["13744", str(0x4B37)]


def test_deploy_asks_the_board_whether_the_app_is_frozen(vboard):
    board, _ = vboard(sitemod.preset("paper"), seed=3)
    frozen, names = deploy_mod.frozen_app(board.device)
    assert frozen is False  # the unix port's firmware holds no usloc
    assert names == sorted(os.listdir(board.fs_dir))
    deploy_mod.deploy(board.device, tag_options={"fixes": 1}, log=lambda *_: None, start=False)
    frozen, names = deploy_mod.frozen_app(board.device)
    assert frozen is False and {"lib", "main.py", "site.json", "tag.json"} <= set(names)


def test_a_board_with_the_app_frozen_gets_only_its_site_and_options(vboard, monkeypatch):
    """As on a firmware from `make -C firmware boards`: the probe answers frozen (the unix port
    cannot), deploy copies site.json and tag.json, compiles nothing, and says what shadows or
    wastes space."""
    board, _ = vboard(sitemod.preset("paper"), seed=4)
    os.makedirs(os.path.join(board.fs_dir, "lib"))
    open(os.path.join(board.fs_dir, "tag.mpy"), "wb").close()
    real = deploy_mod.frozen_app
    monkeypatch.setattr(deploy_mod, "frozen_app", lambda port: (True, real(port)[1]))
    monkeypatch.setattr(deploy_mod, "compile_all", lambda *a: pytest.fail("compiled"))
    lines = []
    site = sitemod.preset("paper")
    deploy_mod.deploy(board.device, site, tag_options={"output": "both"}, log=lines.append,
                      start=False)
    assert sorted(os.listdir(board.fs_dir)) == ["lib", "site.json", "tag.json", "tag.mpy"]
    assert os.listdir(os.path.join(board.fs_dir, "lib")) == []
    with open(os.path.join(board.fs_dir, "site.json")) as f:
        assert sitemod.from_dict(json.load(f)).to_dict() == site.to_dict()
    with open(os.path.join(board.fs_dir, "tag.json")) as f:
        assert json.load(f) == {"output": "both", "site": "site.json"}
    assert lines[0].startswith("deploy: usloc and the tag are frozen")
    assert "tag.mpy in the board's folder shadow the frozen modules" in lines[1]
    assert "mpremote rm -r :tag.mpy" in lines[1]
    assert "lib/ on the board is not imported" in lines[2] and len(lines) == 3


def test_the_height_scale_takes_a_warmer_air_out_of_the_fixes(vboard, tmp_path):
    """The air 3 C warmer than at calibration: every range k = c_site / c_air times the true
    one, the fixes nearer the beacons than the deck the tag rides on. With tag.json's
    height_scale the tag measures k from the fixes' height (usloc.sound_scale) and divides it
    out: its k against the twin's own air (twin/air.py, not the tag's formula)."""
    import re
    import statistics

    from usloc_desktop.cli.monitor import calibrated_site
    from usloc_desktop.twin import air

    path = str(tmp_path / "site.json")
    calibrated_site(sitemod.preset("paper"), 41, path)
    site = sitemod.load(path)
    board, _ = vboard(site, seed=41, physics={"temp_c": site.temp_c + 3.0})
    z, k = {}, None
    for span in (0, 64):
        deploy_mod.deploy(board.device, path, tag_options={"height_scale": span, "fixes": 300},
                          log=lambda *_: None, start=False)
        got, _ = read_records(board.device, 300, kinds=("fix",), start=True)
        fixes = [r for r in got if r["type"] == "fix" and r["valid"] and r["settled"]]
        assert len(fixes) > 250
        z[span] = statistics.mean(r["z_mm"] for r in fixes[-100:])
        said = [re.search(r"sound scale ([0-9.]+) of (\d+) fixes", r["message"])
                for r in got if r["type"] == "notice"]
        if span:
            [(k, counted)] = [(float(m.group(1)), int(m.group(2))) for m in said if m]
            assert counted == 64  # the running mean's span reached
        else:
            assert not any(said)
    k_air = air.speed_of_sound(site.temp_c, site.rh) / air.speed_of_sound(site.temp_c + 3.0,
                                                                          site.rh)
    assert 0.9940 < k_air < 0.9950
    assert abs(k - k_air) < 3e-4, (k, k_air)
    # measured (seed 41): k 0.99470 (the air 0.99457); the deck at 2720 mm, the fixes at
    # 2703.4 without the scale, 2720.05 with it
    assert 2720.0 - z[0] > 0.6 * (1.0 - k_air) * 2720.0, z
    assert abs(z[64] - 2720.0) < 2.0, z
