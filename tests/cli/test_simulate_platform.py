"""``poise simulate platform`` and ``poise design platform`` end to end through click."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from poise.cli import main
from poise.cli._platform_cli import AngleParam

FAST = ["--duration", "6", "--slew-start", "0.5", "--slew", "10deg"]


def invoke(*args: str):  # noqa: ANN201
    return CliRunner().invoke(main, list(args))


@pytest.mark.parametrize(
    ("text", "rad"),
    [("90deg", math.pi / 2), ("90°", math.pi / 2), ("1.5rad", 1.5), ("-45 deg", -math.pi / 4),
     ("2e1deg", math.radians(20))],
)  # fmt: skip
def test_angle_units_parsed(text: str, rad: float) -> None:
    assert AngleParam().convert(text, None, None) == pytest.approx(rad, rel=1e-12)


@pytest.mark.parametrize("text", ["90", "90 degrees", "400deg", "abc"])
def test_angle_without_unit_or_out_of_range_refused(text: str) -> None:
    res = invoke("simulate", "platform", "--slew", text, "--no-figures", *FAST[:4])
    assert res.exit_code == 2 and "--slew" in res.output


def test_simulate_prints_the_figures_and_writes_pngs(tmp_path: Path) -> None:
    out = tmp_path / "figs"
    res = invoke("simulate", "platform", *FAST, "--axis", "0,0,1", "--out", str(out))
    assert res.exit_code == 0, res.output
    for text in ("settling time", "time-optimal bound", "overshoot", "peak wheel speed",
                 "pointing error (true)", "estimation error (MEKF)"):  # fmt: skip
        assert text in res.stdout
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs == ["platform_attitude_error.png", "platform_momentum.png",
                    "platform_torques.png", "platform_wheel_speeds.png"]  # fmt: skip
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_json_matches_the_twin(tmp_path: Path) -> None:
    res = invoke("simulate", "platform", *FAST, "--estimator", "truth", "--controller", "lqr",
                 "--seed", "3", "--no-figures", "--json")  # fmt: skip
    assert res.exit_code == 0, res.output
    rep = json.loads(res.stdout)
    assert rep["controller"] == "lqr" and rep["estimator"] == "truth" and rep["seed"] == 3
    from poise.sim.platform_twin import PlatformConfig, PlatformTwin

    tw = PlatformTwin(PlatformConfig(controller="lqr", estimator="truth", slew_start=0.5))
    m = tw.run(math.radians(10), (0, 0, 1), 6.0, 3).metrics()
    assert rep["metrics"]["peak_wheel_speed"] == pytest.approx(m["peak_wheel_speed"], rel=1e-12)
    assert not list(tmp_path.glob("*.png"))


def test_simulate_errors(tmp_path: Path) -> None:
    res = invoke("simulate", "platform", "--axis", "0,0,0", "--no-figures")
    assert res.exit_code == 2 and "zero vector" in res.output
    res = invoke("simulate", "platform", "--axis", "1,2", "--no-figures")
    assert res.exit_code == 2 and "three comma-separated" in res.output
    res = invoke("simulate", "platform", "--duration", "3", "--no-figures")
    assert res.exit_code == 2 and "--slew-start" in res.output
    blocker = tmp_path / "file"
    blocker.write_text("x")
    res = invoke("simulate", "platform", *FAST, "--out", str(blocker / "sub"))
    assert res.exit_code == 1 and "error:" in res.output


def test_design_platform_text_and_json() -> None:
    res = invoke("design", "platform")
    assert res.exit_code == 0, res.output
    for text in ("principal moments", "envelope along body z", "K_p =", "phase margin", "LQR"):
        assert text in res.stdout
    res = invoke("design", "platform", "--wheels", "pyramid", "--json")
    assert res.exit_code == 0, res.output
    rep = json.loads(res.stdout)
    assert rep["wheels"]["n"] == 4 and np.array(rep["lqr"]["K"]).shape == (4, 10)
    j = np.array(rep["plant"]["inertia_kg_m2"])
    kp = np.array(rep["pd"]["kp_N_m_rad"])
    np.testing.assert_allclose(kp, np.diag(j) * 0.5**2, rtol=1e-12)  # K_p = J_ii ω_n²
    # each axis: J s² + K_d s + K_p (gravity stiffness aside): poles near -ζ ω_n
    for m in rep["pd"]["margins"]:
        assert all(re == pytest.approx(-0.45, abs=0.01) for re, _ in m["axis_poles"])


def test_thruster_slew_prints_fuel_against_the_thesis(tmp_path: Path) -> None:
    out = tmp_path / "figs"
    res = invoke("simulate", "platform", "--actuator", "thrusters", "--estimator", "truth",
                 "--slew", "30deg", "--duration", "12", "--slew-start", "0.5", "--out", str(out),
                 "--json", str(tmp_path / "r.json"))  # fmt: skip
    assert res.exit_code == 0, res.output
    for text in ("thruster slew 30°", "γ·2·I·ω_max", "α/ω_max", "settling time (0.1° band)"):
        assert text in res.stdout
    assert (out / "platform_thrusters.png").read_bytes()[:4] == b"\x89PNG"
    rep = json.loads((tmp_path / "r.json").read_text())
    ts = rep["thruster_slew"]
    from poise.plants.actuators3d import cubesat_thrusters
    from poise.plants.platform_presets import cubesat_platform_params

    i_zz = cubesat_platform_params().inertia[2, 2]
    ideal = cubesat_thrusters().gamma * 2 * i_zz * math.radians(5.0)
    assert ts["ideal_fuel"] == pytest.approx(ideal, rel=1e-12)
    assert ts["impulsive_time"] == pytest.approx(6.0, rel=1e-12)  # 30° at 5 °/s
    assert 1.0 <= ts["fuel_ratio"] < 1.3 and rep["actuator"] == "thrusters"


@pytest.mark.parametrize("unload", ["thrusters", "magnetorquers"])
def test_hold_with_unloading_prints_momentum(unload: str) -> None:
    res = invoke("simulate", "platform", "--slew", "0deg", "--unload", unload, "--duration",
                 "20", "--estimator", "truth", "--no-figures", "--json", "-")  # fmt: skip
    assert res.exit_code == 0, res.output
    rep = json.loads(res.stdout)
    mm = rep["momentum"]
    assert rep["unload"] == unload and rep["thruster_slew"] is None
    assert 0 < mm["wheel_fill_end"] < 0.5 and mm["capacity"] == pytest.approx(2e-5 * 200 * math.pi)
    res = invoke("simulate", "platform", "--slew", "0deg", "--unload", unload, "--duration",
                 "20", "--estimator", "truth", "--no-figures")  # fmt: skip
    assert "unloaded momentum" in res.stdout and "of its capacity" in res.stdout
    assert ("along the lab field" in res.stdout) == (unload == "magnetorquers")


def test_unload_with_thruster_slew_refused() -> None:
    res = invoke("simulate", "platform", "--actuator", "thrusters", "--unload", "thrusters",
                 "--no-figures")  # fmt: skip
    assert res.exit_code == 2 and "--unload" in res.output
    res = invoke("simulate", "platform", "--actuator", "thrusters", "--slew", "200deg",
                 "--no-figures")  # fmt: skip
    assert res.exit_code == 2 and "--slew" in res.output
