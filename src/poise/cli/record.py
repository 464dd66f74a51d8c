"""``poise record DEVICE -o RUN`` and ``poise replay RUN``: record a device link, replay it.

DEVICE is ``virtual`` (the firmware's Python model), ``simavr`` (the firmware on a simulated
ATmega328P) or a serial port of a board running it, as in ``poise firmware``. The recording
is a run file (:mod:`poise.io.run_file`): every byte both ways with host times, notes, and
the twin's raw IMU samples; a ``kill -9`` leaves it readable with at most the last ~50 ms
lost. ``poise fuse``, ``poise calibrate`` and ``poise noise`` read it directly.

Safety: a real board is never armed unless ``--arm`` is given, by either command.
"""

from __future__ import annotations

import contextlib
import math
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import click

from poise.cli._common import (
    CliError,
    Number,
    PoiseCommand,
    check_paths,
    check_writable,
    echo_result,
    emit_json,
    is_quiet,
    json_option,
    json_to_stdout,
)
from poise.cli._fusion_common import progress
from poise.cli.firmware import _SIM_DEVICES, _open_device, _serial_options

__all__ = ["record", "replay"]


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM ends the command as Ctrl-C does (files closed), in the main thread only."""
    try:
        old = signal.signal(signal.SIGTERM, signal.default_int_handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _check_outputs(out: Path | None, force: bool, json_path: Path | None, inp: Path | None):
    check_paths({"-o/--output": out, "--json": json_path}, {"RUN": inp} if inp else None)
    if json_path is not None and not json_to_stdout(json_path):
        check_writable(json_path)
    if out is not None:
        check_writable(out)
        if out.exists() and not force:
            raise CliError(f"{out} exists; give another name or --force to replace it")


class _Ticker:
    """A progress line on stderr at most once a second."""

    def __init__(self, label: str, total: int | None) -> None:
        from poise.cli._progress import Progress

        self.bar = Progress(total, label, unit=" frames") if total else None
        self.label = label
        self.last = time.monotonic()

    def __call__(self, done: int, extra: str = "") -> None:
        now = time.monotonic()
        if now - self.last < 1.0:
            return
        self.last = now
        if self.bar is not None:
            self.bar.update(done, item=extra)
        else:
            progress(f"{self.label}: {done} {extra}".rstrip())

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# ---------------------------------------------------------------------------------- record
@click.command("record", cls=PoiseCommand)
@click.argument("device_name", metavar="DEVICE")
@click.option(
    "-o", "--output", "output", required=True,
    type=click.Path(dir_okay=False, path_type=Path), help="Run file to write (.poiserun).",
)  # fmt: skip
@click.option(
    "--poll", "poll_rate", type=Number(ge=0.1, le=1000.0, what="a finite rate in Hz"),
    default=None, help="Only poll GET_STATE at this rate (Hz) until Ctrl-C or --duration, "
    "instead of running the twin in the loop.",
)  # fmt: skip
@click.option(
    "--duration", type=Number(ge=0, what="a finite time in s"), default=None,
    help="Twin in the loop: simulated time after the 1 s hold [default: 4]. --poll: seconds "
    "to record [default: until Ctrl-C].",
)  # fmt: skip
@click.option(
    "--tilt-deg", type=Number(gt=-90, lt=90, what="a finite angle in degrees"), default=3.0,
    show_default=True, help="Twin in the loop: initial tilt in degrees.",
)  # fmt: skip
@click.option("--seed", type=int, default=0, show_default=True, help="Sensor-noise seed.")
@click.option(
    "--filter", "filter_name", type=click.Choice(["kalman", "complementary", "kalman-ss"]),
    default="kalman", show_default=True, help="The firmware's estimator.",
)  # fmt: skip
@click.option(
    "--arm/--no-arm", "arm", default=None,
    help="Arm the device and apply its own command [default: --arm on simavr/virtual, "
    "--no-arm on a serial port: estimation only, the board's motor output stays 0].",
)  # fmt: skip
@click.option(
    "--realtime", is_flag=True,
    help="Send the twin's samples at the sensor rate on the wall clock (as a board in the "
    "loop sees them) instead of as fast as the device answers.",
)  # fmt: skip
@click.option("--force", is_flag=True, help="Replace an existing output file.")
@click.option(
    "--build-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
    help="Firmware build directory for simavr [default: firmware/build].",
)  # fmt: skip
@_serial_options
@json_option("the recording's summary")
def record(
    device_name: str, output: Path, poll_rate: float | None, duration: float | None,
    tilt_deg: float, seed: int, filter_name: str, arm: bool | None, realtime: bool,
    force: bool, build_dir: Path | None, baud: int, reset_delay: float, timeout: float,
    json_path: Path | None,
) -> None:  # fmt: skip
    """Record every frame of a device link into a run file (crash-safe).

    By default the digital twin runs in the loop (the recovery of 'poise firmware sil') with
    the firmware as estimator; its raw IMU samples are recorded too. With --poll the device is
    only polled with GET_STATE (never armed). Ctrl-C (or SIGTERM) ends the recording cleanly.
    """
    from poise.hardware.recording import link_snapshot, record_sil, sil_samples
    from poise.io.run_file import Recorder

    if poll_rate is not None and arm:
        raise click.BadParameter("--poll never arms the device; drop --arm", param_hint="--arm")
    _check_outputs(output, force, json_path, None)
    real = device_name not in _SIM_DEVICES
    arm = (not real) if arm is None else arm
    if real and arm:
        click.echo(f"WARNING: --arm: the board on {device_name} will be armed and drive its "
                   "motor. Keep clear of the wheel.", err=True)  # fmt: skip
    what = "poll" if poll_rate is not None else "sil"
    meta: dict[str, Any] = {
        "device": device_name, "command": "record", "mode": what, "serial_port": real,
        "imu_calibrated": False if what == "sil" else None,
    }  # fmt: skip
    interrupted = False
    info: dict[str, Any] = {}
    t_start = time.monotonic()
    with _sigterm_as_interrupt(), contextlib.ExitStack() as stack:
        dev = stack.enter_context(_open_device(device_name, build_dir, baud, timeout, reset_delay))
        rec = stack.enter_context(Recorder(output, meta=meta, overwrite=force))
        stack.callback(dev.close)  # before the recorder's close: its DISARM is recorded
        rec.attach(dev)
        progress(f"recording {device_name} to {output} ({what}) ...")
        try:
            if what == "sil":
                dur = 4.0 if duration is None else max(duration, 0.05)
                ticker = _Ticker("record", sil_samples(dur))
                stack.callback(ticker.close)
                traj = record_sil(
                    dev, rec, tilt_deg=tilt_deg, duration=dur, seed=seed, mode=filter_name,
                    arm=arm, realtime=realtime,
                    on_sample=lambda k: ticker(k, f"{rec.bytes_written / 1e3:.0f} kB"),
                )  # fmt: skip
                info = {"fallen": bool(traj.info["fallen"]), "armed": arm}
                if "loop_lateness" in traj.info:
                    info["loop_lateness"] = traj.info["loop_lateness"]
            else:
                info = _poll(dev, rec, float(poll_rate), duration)
        except KeyboardInterrupt:
            interrupted = True
            progress("interrupted: closing the recording")
        rec.note("stop", {"interrupted": interrupted, **info, **link_snapshot(dev)})
    from poise.io.run_file import read_run

    run = read_run(output)
    s = run.summary
    echo_result(f"recorded {output}: {s.duration:.2f} s, {s.records} records, {s.file_bytes} B")
    echo_result(f"  frames sent:     {_counts(s.frames['tx'])}")
    echo_result(f"  frames received: {_counts(s.frames['rx'])}")
    echo_result(f"  corrupt frames:  {s.corrupt['tx']} sent, {s.corrupt['rx']} received")
    echo_result(f"  IMU samples {s.imu_samples}, SENSOR frames {s.sensor_samples}, "
                f"states {s.states}" + (" (interrupted)" if interrupted else ""))  # fmt: skip
    emit_json(json_path, {
        "path": str(output), "device": device_name, "mode": what, "interrupted": interrupted,
        "wall_s": time.monotonic() - t_start, **info, "summary": s.as_dict(),
    })  # fmt: skip


def _counts(c: dict[str, int]) -> str:
    return ", ".join(f"{v} {k}" for k, v in sorted(c.items(), key=lambda kv: -kv[1])) or "none"


def _poll(dev: Any, rec: Any, rate: float, duration: float | None) -> dict[str, Any]:
    from poise.hardware.base import DeviceError, DeviceTimeout

    with contextlib.suppress(DeviceError):
        rec.note("params", {"params": dev.get_params().__dict__})
    period = 1.0 / rate
    ticker = _Ticker("record", None)
    t0 = time.monotonic()
    n = bad = lost = 0
    try:
        while duration is None or time.monotonic() - t0 < duration:
            try:
                dev.get_state()
                n += 1
            except DeviceTimeout:
                lost += 1
            except DeviceError:
                bad += 1
            ticker(n, f"states ({rec.bytes_written / 1e3:.0f} kB)")
            delay = t0 + (n + bad + lost) * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
    finally:
        ticker.close()
    return {"states_read": n, "bad_replies": bad, "timeouts": lost}


# ---------------------------------------------------------------------------------- replay
class _Speed(click.ParamType):
    name = "speed"

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None):
        if isinstance(value, float):
            return value
        if str(value).strip().lower() in ("max", "inf", "0"):
            return 0.0
        try:
            x = float(value)
        except ValueError:
            x = math.nan
        if not (math.isfinite(x) and x > 0):
            self.fail(f"must be a positive factor, 0 or 'max'; got {value!r}", param, ctx)
        return x


@click.command("replay", cls=PoiseCommand)
@click.argument("run_path", metavar="RUN", type=click.Path(exists=True, path_type=Path))
@click.option(
    "--device", "device_name", default=None, metavar="DEVICE",
    help="virtual, simavr or a serial PORT [default: the recorded device when it was virtual "
    "or simavr, else virtual].",
)  # fmt: skip
@click.option(
    "--speed", type=_Speed(), default=1.0, show_default=True,
    help="Time scale: 1 the recorded timing, 2 twice as fast, 0 or 'max' as fast as possible.",
)  # fmt: skip
@click.option(
    "-o", "--output", "output", type=click.Path(dir_okay=False, path_type=Path), default=None,
    help="Also record the replayed session to this run file.",
)  # fmt: skip
@click.option(
    "--arm", is_flag=True,
    help="Send the recording's ARM frames to a serial board (never sent to one without it).",
)  # fmt: skip
@click.option("--force", is_flag=True, help="Replace an existing -o file.")
@click.option(
    "--build-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
    help="Firmware build directory for simavr [default: firmware/build].",
)  # fmt: skip
@_serial_options
@json_option("the comparison of the replies")
def replay(
    run_path: Path, device_name: str | None, speed: float, output: Path | None, arm: bool,
    force: bool, build_dir: Path | None, baud: int, reset_delay: float, timeout: float,
    json_path: Path | None,
) -> None:  # fmt: skip
    """Re-send RUN's host-to-device frames to a device and compare its replies.

    The frames go out at the recorded times scaled by --speed; each reply is compared with the
    one recorded (per field the largest |difference| of the tilt, bias and rate estimates, the
    accelerometer tilt and the motor command; the replies that differ at all). A run recorded
    from virtual or simavr replays on the same kind bit for bit.
    """
    from poise.hardware.replay import STATE_FIELDS, replay_run
    from poise.io.run_file import Recorder, read_run

    _check_outputs(output, force, json_path, run_path)
    run = read_run(run_path)
    recorded = str(run.meta.get("device", ""))
    if device_name is None:
        device_name = recorded if recorded in _SIM_DEVICES else "virtual"
    real = device_name not in _SIM_DEVICES
    if run.summary.dropped_bytes:
        progress(f"note: {run_path}: {run.summary.dropped_bytes} bytes of a torn tail dropped "
                 f"({run.summary.tail_problem})")  # fmt: skip
    with _sigterm_as_interrupt(), contextlib.ExitStack() as stack:
        dev = stack.enter_context(_open_device(device_name, build_dir, baud, timeout, reset_delay))
        rec = None
        if output is not None:
            rec = stack.enter_context(Recorder(output, overwrite=force, meta={
                "device": device_name, "command": "replay", "replay_of": str(run_path),
                "speed": speed, "serial_port": real,
            }))  # fmt: skip
            stack.callback(dev.close)
            rec.attach(dev)
        n = len([c for c in run.chunks if c.kind == 1])
        ticker = _Ticker("replay", n)
        stack.callback(ticker.close)
        how = "as fast as possible" if speed == 0 else f"at {speed:g}x"
        progress(f"replaying {run_path} ({n} chunks) into {device_name} {how} ...")
        try:
            res = replay_run(run, dev, speed=speed, allow_arm=arm or not real, progress=ticker)
        except KeyboardInterrupt:
            raise CliError("replay interrupted") from None
        if rec is not None:
            rec.note("stop", {"replay": res.as_dict()})
    echo_result(
        f"replay of {run_path} (recorded on {recorded or '?'}) into {device_name}, {how}: "
        f"{res.elapsed:.2f} s for {res.recorded_duration:.2f} s recorded"
    )
    echo_result(f"  requests {res.requests}, sent {res.sent}, ARM skipped {res.skipped_arm}, "
                f"corrupt not re-sent {res.not_resent}")  # fmt: skip
    echo_result(f"  replies: {res.recorded_replies} recorded, {res.replayed_replies} now, "
                f"{res.missing} missing; {res.paired} paired, {res.identical} identical, "
                f"{res.type_mismatches} of another type")  # fmt: skip
    echo_result(f"\n  {'field':<10}{'max |diff|':>14}{'mismatches':>12}   ({res.states} states)")
    units = {"theta": "rad", "bias": "rad/s", "rate": "rad/s", "theta_acc": "rad", "u": "V"}
    for f in STATE_FIELDS:
        echo_result(f"  {f:<10}{res.max_abs[f]:>10.3g} {units[f]:<5}{res.mismatches[f]:>10d}")
    other = {k: v for k, v in res.mismatches.items() if k not in STATE_FIELDS and v}
    if other:
        echo_result("  other fields differing: " + ", ".join(f"{k} {v}" for k, v in other.items()))
    echo_result("\n  " + ("EQUAL: every reply identical" if res.equal else "DIFFERENT"))
    if not is_quiet() and output is not None:
        progress(f"wrote {output}")
    emit_json(json_path, {
        "run": str(run_path), "recorded_device": recorded, "device": device_name,
        "speed": speed, **res.as_dict(),
    })  # fmt: skip
