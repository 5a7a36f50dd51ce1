"""The board's commands (vboard, deploy, monitor): --site takes a preset name or a site file,
vboard's --speed is in m/s, bad input is one line on stderr and exit code 2."""
import json
import math
import os
import signal
import time

import pytest

import test_board_e2e
from usloc import site as sitemod
from usloc_desktop import cli

vboard = test_board_e2e.vboard  # the fixture, found by its name here


def run(capsys, *argv):
    rc = cli.main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def _site_file(tmp_path):
    """A site of 4 beacons named "four" (not the paper's 3)."""
    d = sitemod.preset("paper").to_dict()
    d["name"] = "four"
    d["beacons"].append({"id": 4, "x_mm": 900.0, "y_mm": -1500.0, "z_mm": 0.0})
    path = tmp_path / "four.json"
    path.write_text(json.dumps(d))
    return str(path)


class _Fake:
    """Stands for the board and the world server that vboard.launch returns."""

    def __init__(self, closed):
        self.device = "/dev/pts/none"
        self.fs_dir = self.address = "none"
        self.closed = closed

    def close(self):
        self.closed.append(self)


@pytest.fixture
def vboard_run(monkeypatch):
    """Runs `usloc vboard ARGS` up to its first sleep (then Ctrl-C); returns (exit code, what
    launch was given, the objects closed)."""
    from usloc_desktop.board import vboard as vboard_mod

    def start(capsys, *argv):
        given, closed = {}, []

        def launch(site, fs_dir, seed, silent, trajectory, keep_log, log):
            given.update(site=site, seed=seed, silent=silent, trajectory=trajectory, log=log)
            return _Fake(closed), _Fake(closed)

        def sleep(s):
            raise KeyboardInterrupt

        monkeypatch.setattr(vboard_mod, "launch", launch)
        monkeypatch.setattr(time, "sleep", sleep)
        monkeypatch.setattr(signal, "signal", lambda *a: None)  # not this process's SIGTERM
        rc, out, err = run(capsys, "vboard", *argv)
        return rc, err, given, closed

    return start


def test_vboard_takes_a_preset_and_its_speed_in_m_s(vboard_run, capsys):
    rc, _, given, closed = vboard_run(capsys, "--site", "paper", "--speed", "0.25",
                                      "--silent", "2")
    assert rc == 130 and len(closed) == 2  # Ctrl-C: the board and the world closed
    assert given["site"].name == "paper" and given["silent"] == [2]
    path = given["trajectory"]
    assert path.speed == 250.0  # mm/s
    # 0.2 s at 0.25 m/s: 50 mm along the first leg (a 24-gon of radius 300 mm: legs of 78.3 mm)
    assert path.legs[0][2] == pytest.approx(600 * math.sin(math.pi / 24))
    (x0, y0, _), (x, y, _) = path.position(0), path.position(0.2e6)
    assert math.hypot(x - x0, y - y0) == pytest.approx(50.0)
    given["log"]("interpreter restarted (it exited)")  # the board's events go to stderr
    assert capsys.readouterr().err == "interpreter restarted (it exited)\n"


def test_vboard_speed_default_is_0_5_m_s_and_a_file_still_works(vboard_run, capsys, tmp_path):
    rc, _, given, _ = vboard_run(capsys, "--site", _site_file(tmp_path))
    assert rc == 130 and given["site"].name == "four" and len(given["site"].beacons) == 4
    assert given["trajectory"].speed == 500.0  # mm/s: the default 0.5 m/s


@pytest.mark.parametrize("argv, message", [
    (("--speed", "0"), "usloc vboard: error: --speed must be in (0, 5] m/s, got 0.0\n"),
    (("--speed", "500"), "usloc vboard: error: --speed must be in (0, 5] m/s, got 500.0\n"),
    (("--speed", "nan"), "usloc vboard: error: --speed must be in (0, 5] m/s, got nan\n"),
    (("--site", "nowhere"),
     "usloc vboard: error: unknown site preset 'nowhere' (presets: paper)\n")])
def test_vboard_bad_speed_or_site_is_one_line_and_exit_2(vboard_run, capsys, argv, message):
    rc, err, given, _ = vboard_run(capsys, *argv)
    assert (rc, err, given) == (2, message, {})  # nothing started


@pytest.mark.parametrize("spec", ["paper", "{file}"])
def test_monitor_takes_a_preset_or_a_file(capsys, tmp_path, monkeypatch, spec):
    from usloc_desktop.board import monitor as monitor_mod

    plotted = []

    class Plot:
        def __init__(self, site):
            plotted.append(site)

        def add(self, rec):
            pass

    monkeypatch.setattr(monitor_mod, "Plot", Plot)
    monkeypatch.setenv("DISPLAY", ":0")  # the plot is made where a display exists
    host, port_fd = os.openpty()
    try:
        spec = _site_file(tmp_path) if spec == "{file}" else spec
        rc, out, err = run(capsys, "monitor", "--site", spec, "--port", os.ttyname(port_fd),
                           "--seconds", "0.3", "--log", str(tmp_path / "log.jsonl"))
    finally:
        os.close(host)
        os.close(port_fd)
    assert rc == 0 and out == ""
    assert err == "monitor: 0 records, 0 bad checksums, 0 bad records, 0 garbage bytes, " \
                  "0 reconnects\n"
    [site] = plotted
    assert (site.name, len(site.beacons)) == (("paper", 3) if spec == "paper" else ("four", 4))


def test_monitor_bad_site_is_one_line_and_exit_2(capsys, tmp_path):
    rc, out, err = run(capsys, "monitor", "--site", "nowhere", "--port", "none", "--no-plot",
                       "--log", str(tmp_path / "log.jsonl"))
    assert (rc, out) == (2, "")
    assert err == "usloc monitor: error: unknown site preset 'nowhere' (presets: paper)\n"
    assert not (tmp_path / "log.jsonl").exists()  # the site first, then the log


def test_deploy_takes_a_preset(vboard, capsys):
    board, _ = vboard(sitemod.preset("paper"), seed=12)
    rc, out, err = run(capsys, "deploy", "--port", board.device, "--site", "paper", "--no-start",
                       "--output", "both")
    assert rc == 0 and out.startswith("deploy: 16 modules compiled for x64; copying to ")
    fs = board.fs_dir
    with open(os.path.join(fs, "site.json")) as f:
        assert json.load(f) == sitemod.preset("paper").to_dict()
    with open(os.path.join(fs, "tag.json")) as f:
        assert json.load(f) == {"output": "both", "realtime": False, "site": "site.json"}
    assert len(os.listdir(os.path.join(fs, "lib", "usloc"))) == 12
    assert sorted(os.listdir(os.path.join(fs, "lib"))) == \
        ["hw_board.mpy", "hw_virtual.mpy", "nrf24.mpy", "tag.mpy", "usloc"]


def test_deploy_takes_a_port_relative_to_here(vboard, capsys, monkeypatch):
    # mpremote's copies run in a stage folder: the port is made absolute before
    board, _ = vboard(sitemod.preset("paper"), seed=13)
    monkeypatch.chdir(os.path.dirname(board.device))
    rc, out, err = run(capsys, "deploy", "--port", os.path.basename(board.device), "--no-start")
    assert (rc, err) == (0, "")
    with open(os.path.join(board.fs_dir, "tag.json")) as f:
        assert json.load(f)["site"] == "site.json"


def test_deploy_bad_site_is_one_line_and_exit_2_before_the_board_is_asked(capsys, tmp_path):
    rc, out, err = run(capsys, "deploy", "--port", str(tmp_path / "no-such-port"),
                       "--site", "nowhere")
    assert (rc, out) == (2, "")
    assert err == "usloc deploy: error: unknown site preset 'nowhere' (presets: paper)\n"


def test_mpremote_is_asked_again_once_when_the_board_did_not_enter_the_raw_repl(tmp_path,
                                                                                monkeypatch):
    # a tool that answers as mpremote does for a busy board the first N times, then works
    from usloc_desktop.board import deploy as deploy_mod

    def fake(fails):
        tool = tmp_path / ("mpremote%d" % fails)
        count = tmp_path / ("calls%d" % fails)
        tool.write_text("#!/bin/sh\necho x >> %s\n[ $(wc -l < %s) -gt %d ] && echo done "
                        "&& exit 0\n"
                        "echo \"b'MicroPython v1'\"\n"
                        "echo 'mpremote.transport.TransportError: %s' >&2\nexit 1\n"
                        % (count, count, fails, deploy_mod.NO_RAW_REPL))
        tool.chmod(0o755)
        monkeypatch.setattr(deploy_mod, "tool", lambda name: str(tool))
        return count

    calls = fake(1)
    assert deploy_mod.mpremote("/dev/null", "exec", "pass").strip() == "done"
    assert calls.read_text().count("x") == 2
    calls = fake(2)
    with pytest.raises(deploy_mod.DeployError, match="could not enter raw repl") as e:
        deploy_mod.mpremote("/dev/null", "exec", "pass")
    assert calls.read_text().count("x") == 2  # once more, not for ever
    assert str(e.value).endswith("raw repl\nb'MicroPython v1'")  # what the board said instead
