"""``poise dashboard``: help, the URL with its token, refusal without it, Ctrl-C disarms."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import urllib.error
import urllib.request

import pytest
from click.testing import CliRunner

from poise.cli import main


def test_help_names_the_devices_and_the_safety_rules():
    r = CliRunner().invoke(main, ["dashboard", "--help"])
    assert r.exit_code == 0
    for word in ("virtual", "simavr", "--host", "--port", "--no-browser", "token", "disarm"):
        assert word in r.output
    assert "dashboard" in CliRunner().invoke(main, ["--help"]).output


def test_bad_options_are_refused(tmp_path):
    r = CliRunner().invoke(main, ["dashboard", "virtual", "--port", "70000"])
    assert r.exit_code == 2 and "70000" in r.output
    r = CliRunner().invoke(main, ["dashboard", "virtual", "--record-dir", str(tmp_path / "no")])
    assert r.exit_code != 0 and "not a directory" in r.output


def test_it_serves_with_a_token_and_ctrl_c_stops_it_disarmed():
    proc = subprocess.Popen(
        [sys.executable, "-m", "poise", "dashboard", "virtual", "--port", "0", "--no-browser"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        line = proc.stdout.readline()
        assert "http://127.0.0.1:" in line and "?token=" in line
        url = line[line.index("http://") :].strip()
        base, token = url.split("/?token=")
        assert len(token) >= 32
        with pytest.raises(urllib.error.HTTPError) as exc:
            urllib.request.urlopen(base + "/", timeout=10)
        assert exc.value.code == 403
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200 and b"poise dashboard" in r.read()
        with urllib.request.urlopen(f"{base}/api/status?token={token}", timeout=10) as r:
            assert json.load(r)["armed"] is False
    finally:
        time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    assert "the device is disarmed" in err and "Traceback" not in err
