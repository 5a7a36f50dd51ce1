"""The fault suite on the virtual board (the real tag app on the MicroPython unix port): every
kind of corrupted site.json the tag keeps running through and says why every second, until a
good file arrives; every kind of bad tag.json said once, the defaults used; a beacon that stops
answering and comes back. (The world server's outage and restart: test_board_e2e; unplug,
replug and reset during monitor: test_monitor.)"""
import json
import math
import os
import shutil
import time

import pytest

from test_board_e2e import read_records, vboard  # noqa: F401 (the fixture, by its name)
from usloc import site as sitemod
from usloc_desktop.board import deploy as deploy_mod
from usloc_desktop.board import stream


def _paper(**change):
    d = sitemod.preset("paper").to_dict()
    d.update(change)
    return d


def _b(i, x, y):
    return {"id": i, "x_mm": x, "y_mm": y, "z_mm": 0}


# (what is written at site.json: bytes, or None for a folder; the words every notice holds)
BAD_SITES = [
    ("latin1", json.dumps(_paper(name="caf\u00e9"), ensure_ascii=False).encode("latin-1"),
     "not UTF-8 text"),
    ("utf16", json.dumps(_paper()).encode("utf-16"), "UTF-16 text"),
    ("random", bytes(range(256)) * 3, "not UTF-8 text"),
    ("deep", b"[" * 1000 + b"]" * 1000, "nested deeper than 8"),
    ("big", b'{"name": "' + b"x" * 200000 + b'"}', "larger than 32768 bytes"),
    ("empty", b"", "not valid JSON"),
    ("far", json.dumps(_paper(beacons=[_b(1, 0, 0), _b(2, 1e300, 0), _b(3, 900, 1500)]))
     .encode(), "beacons[1].x_mm: 1e+300 is outside"),
    ("huge int", json.dumps(_paper(plane_z_mm=10 ** 400)).encode(),
     "plane_z_mm: an integer of 401 digits is outside"),
    ("line", json.dumps(_paper(beacons=[_b(1, 0, 0), _b(2, 900, 0), _b(3, 1800, 0)])).encode(),
     "beacons: all on one line"),
    ("ts", json.dumps(_paper(capture={"ts_us": 1e300})).encode(), "capture.ts_us"),
    ("folder", None, "cannot read (a directory)"),
]


def _write(path, data):
    if os.path.isdir(path):
        shutil.rmtree(path)
    elif os.path.exists(path):
        os.remove(path)
    if data is None:
        os.mkdir(path)
    else:
        with open(path + ".new", "wb") as f:
            f.write(data)
        os.replace(path + ".new", path)


def _notices_until(port, parser, words, count, timeout_s):
    """ERROR notices read until `count` of them hold words (those before may be the last
    file's): (the matching ones, when the first came, when the last came)."""
    hits = []
    end = time.monotonic() + timeout_s
    while len(hits) < count and time.monotonic() < end:
        got, _ = read_records(port, 1, kinds=("notice",), timeout_s=end - time.monotonic(),
                              parser=parser)
        for r in got:
            if r["type"] == "notice" and r["level"] == "ERROR":
                assert r["message"].startswith("site file site.json: "), r
                if words in r["message"]:
                    hits.append((time.monotonic(), r))
    return hits


def test_every_kind_of_bad_site_file_is_said_every_second_until_a_good_one(vboard):  # noqa: F811
    board, _ = vboard(sitemod.preset("paper"), seed=21)
    deploy_mod.deploy(board.device, tag_options={"fixes": 5}, log=lambda *_: None, start=False)
    path = os.path.join(board.fs_dir, "site.json")
    good = json.dumps(sitemod.preset("paper").to_dict()).encode()
    _write(path, BAD_SITES[0][1])
    parser = stream.StreamParser()
    deploy_mod.start_app(board.device)
    for name, data, words in BAD_SITES:
        _write(path, data)
        hits = _notices_until(board.device, parser, words, 2, 20)
        assert len(hits) == 2, (name, [r["message"] for _, r in hits])
        # once a second: the tag's clock between them (ticks_ms), 1 s apart within 0.5 s
        ts = [r["t_ms"] for _, r in hits]
        assert all(700 <= b - a <= 1600 for a, b in zip(ts, ts[1:])), (name, ts)
        assert all(len(r["message"]) <= 200 + len("site file site.json: ") for _, r in hits)
    _write(path, good)
    got, _ = read_records(board.device, 5, timeout_s=20, parser=parser)
    fixes = [r for r in got if r["type"] == "fix"]
    assert len(fixes) == 5 and all(f["valid"] for f in fixes[1:])
    assert board.proc.poll() is None and parser.bad_checksum == 0


@pytest.mark.parametrize("name,data,words", [
    ("folder", None, "tag.json: cannot read (a directory); using the defaults"),
    ("latin1", '{"output": "b\xf6th"}'.encode("latin-1"),
     "tag.json: not UTF-8 text; save it as UTF-8; using the defaults"),
    ("deep", b"{\"board\": " * 20 + b"1" + b"}" * 20,
     "tag.json: nested deeper than 8; using the defaults"),
    ("huge", json.dumps({"fixes": 10 ** 40}).encode(),
     "tag.json: fixes: an integer of 41 digits is outside -1..1073741824; using the defaults"),
])
def test_a_bad_tag_json_is_said_and_the_defaults_run(vboard, name, data, words):  # noqa: F811
    board, _ = vboard(sitemod.preset("paper"), seed=22)
    deploy_mod.deploy(board.device, tag_options={"fixes": 3}, log=lambda *_: None, start=False)
    _write(os.path.join(board.fs_dir, "tag.json"), data)
    got, _ = read_records(board.device, 5, timeout_s=30, start=True)
    errors = [r["message"] for r in got if r["type"] == "notice" and r["level"] == "ERROR"]
    assert errors == [words]
    assert sum(r["type"] == "fix" for r in got) >= 5  # the defaults: fixes for ever


def _read(port, parser, count, timeout_s):
    """The next `count` fixes (and the records between) from an open port."""
    got = []
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and sum(r["type"] == "fix" for r in got) < count:
        got += parser.feed(port.read(4096))
    return got


def test_a_beacon_that_stops_answering_makes_invalid_fixes_and_comes_back(vboard):  # noqa: F811
    import serial

    # the paper's three beacons: with one silent no fix can be made; the tag says why in each
    # record (the beacon's reason, the fix's "count"), scans, and takes it back once it answers
    site = sitemod.preset("paper")
    board, server = vboard(site, seed=23)
    deploy_mod.deploy(board.device, site, tag_options={}, log=lambda *_: None, start=False)
    parser = stream.StreamParser()
    with serial.Serial(board.device, 115200, timeout=0.2) as port:  # one open: nothing flushed
        deploy_mod.start_app(board.device)
        got = _read(port, parser, 20, 30)
        assert all(f["valid"] for f in got[-5:] if f["type"] == "fix")
        server.silent.add(2)
        got += _read(port, parser, 40, 40)
        server.silent.discard(2)
        got += _read(port, parser, 20, 30)
    fixes = [r for r in got if r["type"] == "fix"]
    notes = [r["message"] for r in got if r["type"] == "notice"]
    seqs = [f["seq"] for f in fixes]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))  # no record lost on the way
    bad = [k for k, f in enumerate(fixes) if not f["valid"]]
    # one run of invalid fixes while beacon 2 was silent (40 or more), each saying why: no
    # arrival, or one held after a miss (noise passing the detector, test below; and its first
    # true arrival back)
    assert bad and bad == list(range(bad[0], bad[-1] + 1)) and len(bad) >= 40, bad
    assert bad[0] >= 20 and all(fixes[k]["reason"] == "count" and dict(
        (b["id"], b["reason"]) for b in fixes[k]["beacons"] if b["id"] != 2) == {1: "ok", 3: "ok"}
        for k in bad)
    reason2 = [[b["reason"] for b in fixes[k]["beacons"] if b["id"] == 2][0] for k in bad]
    assert reason2[-1] == "unconfirmed" and set(reason2) == {"low_snr", "unconfirmed"}
    assert "track lost after 2 invalid fixes: scanning" in notes
    # and back: every fix after it valid, from all three
    after = fixes[bad[-1] + 1:]
    assert len(after) >= 20 and all(
        f["valid"] and [b["reason"] for b in f["beacons"]] == ["ok"] * 3 for f in after)
    assert parser.bad_checksum == 0 and len(fixes) >= 80


def test_a_short_soak_has_no_invalid_fix_no_gap_and_a_flat_heap():
    # tools/soak.py's profile for a few seconds (its long run: `tools/soak.py 600`): the tag's
    # own status notices carry the heap
    import importlib.util

    from conftest import ROOT

    spec = importlib.util.spec_from_file_location("soak", os.path.join(ROOT, "tools", "soak.py"))
    soak = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(soak)
    r = soak.soak(8, notices=2)  # 8 s at least, on until 2 notices (20 s of the tag's clock)
    assert r["fixes"] >= 200 and r["invalid_fixes"] == 0 and r["sequence_gaps"] == 0, r
    assert r["reconnects"] == 0 and r["bad_checksum"] == 0 and r["bad_format"] == 0, r
    assert r["status_notices"] >= 2 and abs(r["heap_trend_bytes"]) <= 64, r


class _Scripted:
    """A hardware face for device/tag.py on CPython: each beacon's next frame from frames[id],
    a list consumed in order, None a failed capture (the clock as hw_virtual's)."""

    def __init__(self, frames, period):
        self.frames = frames
        self.period = period
        self.t_us = 0
        self.buf = None

    def now_us(self):
        return self.t_us

    def start(self, pkt, buf):
        from usloc import radio

        frame = self.frames[radio.decode(bytes(pkt))[1]].pop(0)
        if frame is not None:  # None: the capture fails (no_frame)
            buf[:] = frame
        self.buf = buf if frame is not None else None

    def wait(self):
        self.t_us = (self.t_us + self.period) & 0x3FFFFFFF
        return self.buf


def test_arrivals_from_a_silent_beacon_never_make_a_valid_fix(monkeypatch):
    # A frame of noise passes the detector's 12 dB about 1 % of the time (measured: 17 valid
    # fixes metres off in 1476 with the paper's beacon 2 silent, before the tag held such
    # arrivals): after a miss the tag takes a beacon back only with two arrivals in a row that
    # agree. Beacon 2 here: misses and, between them, arrivals rendered from places whose ranges
    # differ by over 300 mm one to the next (what noise or another source gives at random
    # instants), then its true frames again.
    import random
    import sys

    from conftest import ROOT
    from usloc import _mp, dsp, records
    from usloc_desktop.twin.world import World

    monkeypatch.setitem(sys.modules, "micropython", _mp.micropython)
    monkeypatch.syspath_prepend(ROOT + "/device")
    import tag

    site = sitemod.preset("paper")
    world = World(site, seed=31)
    here = (100.0, -200.0, site.plane_z_mm)
    b2 = site.beacon(2).xyz()
    rng = random.Random(5)
    det = dsp.Detector()
    ghosts, ghost = [here], []
    while len(ghost) < 7:  # each ghost heard, its range over 300 mm from the one before
        g = (rng.uniform(-1500, 1500), rng.uniform(-1500, 1500), here[2])
        frame = bytes(world.frame(2, g))
        if abs(math.dist(g, b2) - math.dist(ghosts[-1], b2)) > 300.0 and \
                det.detect(frame).code == dsp.ARRIVAL_OK:
            ghosts.append(g)
            ghost.append(frame)
    real = {b.id: bytes(world.frame(b.id, here)) for b in site.beacons}
    silent = [None, ghost[0], ghost[1], None, ghost[2], None, None, ghost[3], ghost[4], ghost[5],
              None, ghost[6]]
    frames = {1: [real[1]] * 40, 3: [real[3]] * 40, 2: [real[2]] * 10 + silent + [real[2]] * 18}
    hw = _Scripted(frames, sitemod.period_us(site.capture))
    out = bytearray()

    class Out:
        def write(self, b):
            out.extend(bytes(b))

    t = tag.Tag(site, hw, Out(), dict(tag.DEFAULTS), records.Encoder())
    for _ in range(40):
        t.fix()
    fixes = [r for r in stream.StreamParser().feed(bytes(out)) if r["type"] == "fix"]
    reason2 = [dict((b["id"], b["reason"]) for b in f["beacons"])[2] for f in fixes]
    # the first true frame after the last ghost is held too: it agrees with nothing before it
    assert reason2 == ["ok"] * 10 + ["unconfirmed" if f else "no_frame" for f in silent] + \
        ["unconfirmed"] + ["ok"] * 17
    assert [f["valid"] for f in fixes] == [True] * 10 + [False] * 13 + [True] * 17
    # every valid fix where the first was (the site is not calibrated to the twin's offsets)
    first = (fixes[0]["x_mm"], fixes[0]["y_mm"])
    assert all(math.dist((f["x_mm"], f["y_mm"]), first) < 20.0 for f in fixes if f["valid"])
