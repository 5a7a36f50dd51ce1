"""Every board file compiles for the tag's Cortex-M4F with mpy-cross: viper and native code
included (a viper construct the ARM emitter rejects fails here, not on the robot)."""
import glob
import os
import subprocess

import pytest

from conftest import ROOT, venv_tool

BOARD_FILES = sorted(glob.glob(os.path.join(ROOT, "shared", "usloc", "*.py")) +
                     glob.glob(os.path.join(ROOT, "device", "**", "*.py"), recursive=True))


def test_there_are_board_files():
    names = {os.path.basename(p) for p in BOARD_FILES}
    assert {"dsp.py", "solve.py", "ranging.py", "site.py", "coverage.py", "radio.py"} <= names


@pytest.mark.parametrize("path", BOARD_FILES, ids=lambda p: os.path.relpath(p, ROOT))
def test_compiles_for_cortex_m4f(path, tmp_path):
    exe = venv_tool("mpy-cross")
    assert exe, "mpy-cross is not installed (pip install mpy-cross)"
    out = tmp_path / "out.mpy"
    p = subprocess.run([exe, "-march=armv7emsp", "-o", str(out), path], capture_output=True,
                       text=True)
    assert p.returncode == 0, p.stderr
    data = out.read_bytes()
    assert data[0] == ord("M") and data[1] == 6  # mpy format v6
    # byte 2 bits 2..7: the native arch, armv7emsp (7 in MicroPython's enum) once the file holds
    # viper or native code, 0 when it is bytecode only
    if path.endswith("dsp.py"):
        assert data[2] >> 2 == 7


def test_deploy_refuses_a_board_whose_mpy_sub_version_differs(monkeypatch):
    from usloc_desktop.board import deploy

    emits = deploy.mpy_cross_version()
    monkeypatch.setattr(deploy, "frozen_app", lambda port: (False, []))
    monkeypatch.setattr(deploy, "board_arch", lambda port: ("x64", emits[0], emits[1] ^ 1))
    with pytest.raises(deploy.DeployError) as e:
        deploy.deploy("no-such-port", log=lambda *_: None)
    assert str(e.value) == "the board loads .mpy v%d.%d, mpy-cross here emits v%d.%d" % (
        emits[0], emits[1] ^ 1, emits[0], emits[1])


@pytest.mark.parametrize("answer, message", [
    (subprocess.TimeoutExpired("mpremote", 60),
     "mpremote exec import sys; print(getattr(sys.implementation, '_mpy', 0)): no answer within "
     "60 s"),
    (subprocess.CompletedProcess("mpremote", 0, "", ""),
     "the board did not report its .mpy version (got '')")])
def test_a_board_that_does_not_answer_is_a_deploy_error(monkeypatch, answer, message):
    from usloc_desktop.board import deploy

    def run(*a, **kw):
        if isinstance(answer, Exception):
            raise answer
        return answer

    monkeypatch.setattr(deploy.subprocess, "run", run)
    with pytest.raises(deploy.DeployError) as e:
        deploy.board_arch("no-such-port")
    assert str(e.value) == message
