"""Firmware in C (firmware/): cross builds with arm-none-eabi-gcc, host tests with the system gcc.

`make -C firmware` runs once per session into a temporary directory; every C host test
prints its failures and a "<n> checks, <f> failures" line, asserted here. The radio decoder is
checked against every vector of tests/vectors/radio_trigger.json, the expected fields coming
from the JSON (the Python encoder), not from the C."""
import json
import os
import re
import subprocess

import pytest

from conftest import ROOT

FIRMWARE = os.path.join(ROOT, "firmware")
VECTORS = os.path.join(ROOT, "tests", "vectors", "radio_trigger.json")


def make(*args, check=True):
    p = subprocess.run(["make", "-C", FIRMWARE, *args], capture_output=True, text=True)
    if check:
        assert p.returncode == 0, p.stdout + p.stderr
    return p


@pytest.fixture(scope="session")
def build(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("firmware"))
    p = make("-j2", "BUILD=" + out, "all", "host")
    return out, p.stdout


def sizes(stdout):
    """{basename: (text, data, bss)} from the arm-none-eabi-size lines."""
    rows = {}
    for m in re.finditer(r"^\s*(\d+)\s+(\d+)\s+(\d+)\s+\d+\s+[0-9a-f]+\s+(\S+)$", stdout, re.M):
        rows[os.path.relpath(m.group(4))] = tuple(int(m.group(i)) for i in (1, 2, 3))
    return {os.path.basename(os.path.dirname(k)) + "/" + os.path.basename(k): v
            for k, v in rows.items()}


def run(build, name, *args):
    p = subprocess.run([os.path.join(build[0], "host", name), *args], capture_output=True,
                       text=True)
    return p


def test_beacon_image_fits_the_f303(build):
    out, stdout = build
    row = [v for k, v in sizes(stdout).items() if k.endswith("beacon.elf")]
    assert len(row) == 1, stdout
    text, data, bss = row[0]
    # startup + clock + SPI + radio + decoder + burst: a few KiB; the F303x8 has 64 KiB / 12 KiB
    assert 1000 < text + data < 8 * 1024
    assert data + bss < 1024
    assert os.path.getsize(os.path.join(out, "beacon.bin")) == text + data
    assert re.search(r"beacon: flash \d+ B, RAM \d+ B static \+ stack", stdout)


def test_adccap_objects_cross_compile_for_both_targets(build):
    table = sizes(build[1])
    for target in ("g4", "f4"):
        for obj in ("adccap_core.o", "adccap_%s.o" % target):
            text, data, bss = table["adccap-%s/%s" % (target, obj)]
            # no static state in the core or register layers: the binding owns it
            assert 200 < text < 2048 and data == 0 and bss == 0, (target, obj, text, data, bss)


def test_beacon_id_is_checked_at_build_time(tmp_path):
    bad = make("BUILD=" + str(tmp_path), "BEACON_ID=255", "beacon", check=False)
    assert bad.returncode != 0
    assert "BEACON_ID must be 1..254" in bad.stderr


def beacon_ident(out):
    """(network, id) as stored in the image: the beacon_ident record, located with nm and read
    back from beacon.bin (the BIN starts at the flash origin, 0x08000000)."""
    nm = subprocess.run(["arm-none-eabi-nm", "-S", os.path.join(out, "beacon.elf")],
                        capture_output=True, text=True, check=True).stdout
    rows = [line.split() for line in nm.splitlines() if line.endswith(" beacon_ident")]
    assert len(rows) == 1, nm
    addr, size = int(rows[0][0], 16), int(rows[0][1], 16)
    assert size == 2
    with open(os.path.join(out, "beacon.bin"), "rb") as f:
        image = f.read()
    off = addr - 0x08000000
    return tuple(image[off:off + size])


def test_beacon_id_rebuilds_in_the_same_tree(tmp_path):
    # One tree, several identities in turn: each build must carry its own, including the
    # switch back to an identity whose objects were built before.
    out = str(tmp_path)
    for network, beacon in [(0, 2), (0, 3), (0, 2), (7, 2)]:
        make("BUILD=" + out, "BEACON_ID=%d" % beacon, "BEACON_NETWORK=%d" % network, "beacon")
        assert beacon_ident(out) == (network, beacon)
    again = make("BUILD=" + out, "BEACON_ID=2", "BEACON_NETWORK=7", "beacon")
    assert "gcc" not in again.stdout  # same identity: nothing recompiled or relinked


def test_decoder_matches_every_shared_vector(build):
    with open(VECTORS) as f:
        vectors = json.load(f)
    cases = [(v["hex"], "ok %d %d %d %d %d" % (v["network"], v["beacon"], v["sequence"],
                                               v["command"], v["arg"]))
             for v in vectors["valid"]]
    cases += [(v["hex"], "err " + v["why"]) for v in vectors["invalid"]]
    assert len(vectors["valid"]) >= 7 and len(vectors["invalid"]) >= 9
    p = run(build, "test_protocol", *[h for h, _ in cases])
    assert p.returncode == 0, p.stdout
    lines = p.stdout.splitlines()
    assert lines[:len(cases)] == [want for _, want in cases]
    assert lines[-1] == "1 checks, 0 failures"  # CRC of "123456789" = 0x29B1


@pytest.mark.parametrize("name, min_checks", [
    ("test_trigger", 18),
    ("test_nrf24", 40),
    ("test_burst", 35),
    ("test_board", 8),
    ("test_adccap_core", 75),
    ("test_adccap_regs", 170),
    ("test_emucap_core", 5000),
])
def test_host_unit(build, name, min_checks):
    p = run(build, name)
    m = re.search(r"^(\d+) checks, (\d+) failures$", p.stdout, re.M)
    assert m, p.stdout + p.stderr
    assert p.returncode == 0 and m.group(2) == "0", p.stdout
    assert int(m.group(1)) >= min_checks, p.stdout
