"""A real-time bench session: the digital twin's plant in wall-clock time, a device in the loop.

:class:`LiveRig` runs a background thread that, every sensor period of the twin (10 ms for the
thesis prototype), samples the twin's sensors (:class:`~poise.sim.twin_sensors.TwinSensors`),
sends the sample as a SENSOR frame to the device through the software-in-the-loop estimator
(:class:`~poise.hardware.sil.FirmwareEstimator`, with :func:`~poise.hardware.sil.sil_params`:
the same calibration and tuning as ``poise firmware sil``), and integrates the plant over the
period with the device's motor command applied — only while the device says it is armed;
disarmed, the plant gets 0 V. The device is a :class:`~poise.hardware.VirtualDevice`, a
:class:`~poise.hardware.SimulatedDevice` or a :class:`~poise.hardware.SerialDevice` (a real
board: hardware in the loop, estimation only unless the user arms it).

Each tick appends a row to a :class:`~poise.hardware.telemetry.TelemetryBuffer` (true and
estimated tilt, rates, wheel speed, voltage, armed, flags, the tick's lateness and the SENSOR
request's round trip). Commands (:data:`COMMANDS`) go through a thread-safe queue and run in
the loop's thread, between ticks, so only that thread talks to the device: :meth:`LiveRig.submit`
returns a :class:`concurrent.futures.Future`, :meth:`LiveRig.call` waits for it.

The body: the rig starts with it held by "hand" at ``tilt_deg`` (it cannot fall; the estimator
converges). ``place`` puts it at a tilt and holds it (for ``hold_s`` seconds, or until
``release``); ``tap`` gives it a torque impulse. A body that falls comes to rest on the stop at
the preset's fall angle.

Safety:

- the rig starts disarmed, and arms only on an ``arm`` command with ``confirm=True`` (and, with
  ``require_client``, while at least one client is attached);
- when the last client detaches (:meth:`LiveRig.detach_client`) and none is back within
  ``grace`` seconds, the rig disarms; likewise when a SENSOR request fails
  (:class:`~poise.hardware.DeviceError`, :class:`~poise.hardware.DeviceTimeout`) and when it
  stops. A disarm that no reply confirms leaves :attr:`LiveRig.armed` ``None``: unknown.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import asdict, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from poise.errors import PoiseError
from poise.hardware.device import Device, DeviceError
from poise.hardware.linkstats import LatencyHistogram
from poise.hardware.protocol import DeviceParams, DeviceState, Mode, StateFlag
from poise.hardware.telemetry import TELEMETRY_COLUMNS, TelemetryBuffer

__all__ = ["COMMANDS", "LiveRig", "RigCommandError"]

#: Commands :meth:`LiveRig.submit` accepts, with their keyword arguments.
COMMANDS = {
    "arm": ("confirm",),
    "disarm": (),
    "place": ("tilt_deg", "hold_s"),
    "release": (),
    "tap": ("impulse",),
    "set_mode": ("mode",),
    "set_params": tuple(f.name for f in fields(DeviceParams)),
    "reset_device": (),
    "record_start": ("name",),
    "record_stop": (),
}
#: Largest tap in N·m·s (10× the twin's default tap).
MAX_TAP = 0.02
#: A tick later than this (s) re-bases the schedule instead of running the missed ticks.
RESYNC_AFTER = 0.25

RecorderFactory = Callable[[Path, dict[str, Any]], Any]


class RigCommandError(PoiseError):
    """A command the rig or the device refused (the message says why)."""


def _default_recorder(path: Path, meta: dict[str, Any]) -> Any:
    try:
        from poise.io.run_file import Recorder
    except ImportError as exc:
        raise RigCommandError(f"recording needs poise.io.run_file: {exc}") from None
    return Recorder(path, meta=meta)


class LiveRig:
    """The twin's plant in real time with ``device`` as estimator and controller.

    Parameters
    ----------
    device : Device
        An open device; the rig does not close it.
    twin : DigitalTwin, optional
        Plant, sensors, rates (default ``DigitalTwin()``, the thesis prototype at 100 Hz).
    seed : int, default 0
        Sensor-noise seed.
    mode : {"kalman", "complementary"}
        The firmware's estimator.
    tilt_deg : float, default 3.0
        Tilt in degrees at which the body is held at the start.
    require_client : bool, default True
        Arm only while a client is attached, and disarm ``grace`` s after the last leaves.
    grace : float, default 0.5
        Seconds without a client before the rig disarms (0 … 1).
    capacity : int, default 6000
        Telemetry rows kept (60 s at 100 Hz).
    record_dir : str or Path, optional
        Where ``record_start`` writes (default the current directory).
    recorder : callable, optional
        ``recorder(path, meta)`` → an object with ``attach(device)``, ``detach()``,
        ``note(kind, dict)`` and ``close()`` (default :class:`poise.io.run_file.Recorder`).
    name : str, default "device"
        How the device is shown (e.g. ``"virtual"``, ``"/dev/ttyACM0"``).
    """

    def __init__(
        self,
        device: Device,
        *,
        twin: Any = None,
        seed: int = 0,
        mode: Mode | str = Mode.KALMAN,
        tilt_deg: float = 3.0,
        require_client: bool = True,
        grace: float = 0.5,
        capacity: int = 6000,
        record_dir: str | Path | None = None,
        recorder: RecorderFactory | None = None,
        name: str = "device",
    ) -> None:
        from poise.hardware.device import _default_gains
        from poise.hardware.sil import FirmwareEstimator, sil_params
        from poise.plants.integrate import _stepper
        from poise.sim.twin import DigitalTwin
        from poise.sim.twin_sensors import TwinSensors

        if not 0.0 <= float(grace) <= 1.0:
            raise ValueError(f"grace must be between 0 and 1 s; got {grace!r}")
        self.device = device
        self.twin = DigitalTwin() if twin is None else twin
        tw = self.twin
        self.name = str(name)
        self.seed = int(seed)
        self.require_client = bool(require_client)
        self.grace = float(grace)
        self.dt = tw.timing.sensor_dt
        self.fall_angle = float(tw.preset.fall_angle)
        self.telemetry = TelemetryBuffer(capacity)
        self.record_dir = Path.cwd() if record_dir is None else Path(record_dir)
        self._recorder_factory = recorder or _default_recorder
        self._sensors = TwinSensors(tw.sensor_spec, tw.preset.params.gravity)
        self._sensors.reset(self.seed)
        self.estimator = FirmwareEstimator(
            device, self._sensors.imu1, self._sensors.imu2,
            calibrated=tw.config.calibration == "calibrated", mode=mode,
            params=sil_params(tw.mu, self.dt),
        )  # fmt: skip
        self.K, self.u_max = _default_gains()
        self._step = _stepper(tw.plant)
        self._x = np.zeros(tw.plant.n_states)
        self._step(self._x, 0.0, self.dt, 1)  # compile the kernel now, not in the first tick
        self._check_tilt(tilt_deg)
        self._x[0] = math.radians(tilt_deg)
        self._hold_until: float | None = math.inf
        self._integral = np.zeros(tw.plant.n_states)
        self._t = 0.0
        self._u = 0.0
        self._armed: bool | None = False
        self._flags = 0
        self._clients = 0
        self._detached_at = time.monotonic()
        self._next_failsafe = 0.0
        self._link_errors = 0
        self._last_error = ""
        self._recorder: Any = None
        self._record_path: Path | None = None
        self.lateness = LatencyHistogram()
        self._resyncs = 0
        self._overruns = 0
        self._events: deque[tuple[float, str]] = deque(maxlen=30)
        self._commands: queue.Queue[tuple[str, dict[str, Any], Future[Any]]] = queue.Queue()
        self._lock = threading.Lock()
        self._snapshot: dict[str, Any] = {}
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._thread: threading.Thread | None = None
        self._start_error: BaseException | None = None
        self._t0 = time.monotonic()

    # ------------------------------------------------------------------ lifecycle
    def start(self, timeout: float = 10.0) -> LiveRig:
        """Start the loop (the device is reset, disarmed, given its mode and parameters).

        Parameters
        ----------
        timeout : float, default 10.0
            Seconds to wait for the device's first replies.

        Returns
        -------
        LiveRig
            ``self``.

        Raises
        ------
        DeviceError
            If the device does not take the reset, mode or parameters.
        """
        if self._thread is not None:
            raise RigCommandError("the rig was already started")
        self._thread = threading.Thread(target=self._run, name="poise-live-rig", daemon=True)
        self._thread.start()
        if not self._ready.wait(timeout):
            self._stop.set()
            raise DeviceError(f"the device did not answer within {timeout} s")
        if self._start_error is not None:
            raise self._start_error
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Disarm, stop recording, end the loop (idempotent).

        Parameters
        ----------
        timeout : float, default 5.0
            Seconds to wait for the loop's thread.
        """
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)

    @property
    def running(self) -> bool:
        """Whether the loop's thread is running."""
        return self._thread is not None and self._thread.is_alive()

    def __enter__(self) -> LiveRig:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def armed(self) -> bool | None:
        """Armed as the device last said; None when that could not be confirmed."""
        return self._armed

    # ------------------------------------------------------------------ clients
    def attach_client(self) -> None:
        """A client (a browser page) is watching."""
        with self._lock:
            self._clients += 1

    def detach_client(self) -> None:
        """A client left; the last one leaving disarms the rig after :attr:`grace` s."""
        with self._lock:
            self._clients = max(0, self._clients - 1)
            self._detached_at = time.monotonic()

    @property
    def clients(self) -> int:
        """Clients attached now."""
        return self._clients

    # ------------------------------------------------------------------ commands
    def submit(self, command: str, **args: Any) -> Future[Any]:
        """Queue ``command`` for the loop's thread.

        Parameters
        ----------
        command : str
            One of :data:`COMMANDS`.
        **args
            Its keyword arguments (:data:`COMMANDS` names them; SI units, but ``tilt_deg``).

        Returns
        -------
        concurrent.futures.Future
            Resolves to the command's result (a dict) or its :class:`RigCommandError`.

        Raises
        ------
        RigCommandError
            For an unknown command or argument, or when the rig is not running.
        """
        if command not in COMMANDS:
            raise RigCommandError(f"unknown command {command!r}; expected one of {list(COMMANDS)}")
        unknown = sorted(set(args) - set(COMMANDS[command]))
        if unknown:
            raise RigCommandError(
                f"{command} takes {', '.join(COMMANDS[command]) or 'no arguments'}; got {unknown}"
            )
        if not self.running:
            raise RigCommandError("the rig is not running")
        fut: Future[Any] = Future()
        self._commands.put((command, args, fut))
        return fut

    def call(self, command: str, timeout: float = 10.0, **args: Any) -> Any:
        """:meth:`submit` and wait for the result.

        Parameters
        ----------
        command : str
            One of :data:`COMMANDS`.
        timeout : float, default 10.0
            Seconds to wait.
        **args
            The command's keyword arguments.

        Returns
        -------
        dict
            The command's result.
        """
        return self.submit(command, **args).result(timeout)

    def _run_commands(self) -> None:
        while True:
            try:
                command, args, fut = self._commands.get_nowait()
            except queue.Empty:
                return
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                result = getattr(self, f"_cmd_{command}")(**args)
            except (RigCommandError, DeviceError, ValueError, TypeError) as exc:
                self._event(f"{command} failed: {exc}")
                fut.set_exception(exc if isinstance(exc, RigCommandError) else
                                  RigCommandError(f"{command}: {exc}"))  # fmt: skip
                if isinstance(exc, DeviceError) and exc.report is None:
                    self._failsafe(f"{command}: {exc}")
            else:
                self._note("command", {"command": command, **args})
                fut.set_result(result)

    def _disarmed_only(self, what: str) -> None:
        if self._armed is not False:
            raise RigCommandError(f"{what} needs the device disarmed: disarm first")

    def _cmd_arm(self, confirm: object = False) -> dict[str, Any]:
        if confirm is not True:
            raise RigCommandError("arm needs confirm=True: the motor will drive the wheel")
        if self.require_client and self._clients == 0:
            raise RigCommandError("arm needs a client watching (none is attached)")
        try:
            st = self.device.arm()
        except DeviceError as exc:
            if exc.report is not None:
                raise RigCommandError(
                    f"the device refused to arm ({exc.report.code.name}): the estimator must "
                    "have its first angle and |tilt| be within the fall limit"
                ) from None
            raise
        self._took(st)
        self._event("armed")
        return {"armed": st.armed}

    def _cmd_disarm(self) -> dict[str, Any]:
        st = self.device.disarm()
        self._armed = False if not st.armed else self._armed
        self._took(st)
        self._event("disarmed")
        return {"armed": st.armed}

    def _cmd_place(self, tilt_deg: float = 3.0, hold_s: float | None = None) -> dict[str, Any]:
        self._check_tilt(tilt_deg)
        if hold_s is not None and not (math.isfinite(float(hold_s)) and float(hold_s) >= 0):
            raise RigCommandError(f"hold_s must be a time >= 0 s or None; got {hold_s!r}")
        self._x[0], self._x[1] = math.radians(float(tilt_deg)), 0.0
        self._hold_until = math.inf if hold_s is None else self._t + float(hold_s)
        self._event(f"body placed at {float(tilt_deg):g} deg")
        return {"tilt_deg": float(tilt_deg), "hold_s": hold_s}

    def _cmd_release(self) -> dict[str, Any]:
        self._hold_until = None
        self._event("body released")
        return {}

    def _cmd_tap(self, impulse: float = 2e-3) -> dict[str, Any]:
        p = float(impulse)
        if not (math.isfinite(p) and abs(p) <= MAX_TAP):
            raise RigCommandError(f"impulse must be a finite N*m*s within +-{MAX_TAP}; got {p!r}")
        self._hold_until = None
        self._x = self.twin.tap_event(p)(self._x)
        self._event(f"tap {p * 1e3:g} mN*m*s")
        return {"impulse": p}

    def _cmd_set_mode(self, mode: str = "kalman") -> dict[str, Any]:
        self._disarmed_only("set_mode")
        try:
            m = Mode[str(mode).upper()]
        except KeyError:
            raise RigCommandError(
                f"mode must be 'kalman' or 'complementary'; got {mode!r}"
            ) from None
        self._took(self.device.set_mode(m))
        self.estimator.mode = m
        self._event(f"estimator: {m.name.lower()}")
        return {"mode": m.name.lower()}

    def _cmd_set_params(self, **values: float) -> dict[str, Any]:
        self._disarmed_only("set_params")
        current = self.estimator.params or self.device.get_params()
        new = replace(current, **{k: float(v) for k, v in values.items()})
        if abs(new.dt - self.dt) > 1e-9:
            raise RigCommandError(f"dt is the rig's sensor period, {self.dt:g} s; got {new.dt:g}")
        try:
            stored = self.device.set_params(new)
        except DeviceError as exc:
            if exc.report is not None:
                raise RigCommandError(f"the device refused the parameters: {exc}") from None
            raise
        self.estimator.params = stored
        self._event("parameters uploaded")
        return asdict(stored)

    def _cmd_reset_device(self) -> dict[str, Any]:
        self.estimator.reset()
        self._armed = False
        self._event("device reset")
        return {}

    def _cmd_record_start(self, name: str = "") -> dict[str, Any]:
        if self._recorder is not None:
            raise RigCommandError(f"already recording to {self._record_path}")
        name = str(name).strip()
        if not name or "/" in name or "\\" in name or name.startswith(".") or "\0" in name:
            raise RigCommandError(f"a recording name is a plain file name; got {name!r}")
        path = self.record_dir / name
        if path.exists():
            raise RigCommandError(f"{path} exists; choose another name")
        rec = self._recorder_factory(path, self.describe())
        rec.attach(self.device)
        self._recorder, self._record_path = rec, path
        self._event(f"recording to {path}")
        return {"path": str(path)}

    def _cmd_record_stop(self) -> dict[str, Any]:
        rec, path = self._recorder, self._record_path
        if rec is None:
            raise RigCommandError("not recording")
        stats = getattr(self.device, "stats", None)
        if stats is not None:
            self._note("link", stats.as_dict())
        self._note("loop", {"lateness": self.lateness.as_dict(), "overruns": self._overruns})
        self._recorder = self._record_path = None
        rec.detach()
        rec.close()
        self._event(f"recording stopped: {path}")
        return {"path": str(path)}

    # ------------------------------------------------------------------ loop
    def _run(self) -> None:
        try:
            self.estimator.reset()
            self.estimator.states.clear()
            self._armed = False
        except BaseException as exc:  # reported by start()
            self._start_error = exc
            self._ready.set()
            return
        self._ready.set()
        self._t0 = time.monotonic()
        base, k = self._t0, 0
        try:
            while not self._stop.is_set():
                deadline = base + k * self.dt
                wait = deadline - time.monotonic()
                if wait > 0 and self._stop.wait(wait):
                    break
                now = time.monotonic()
                late = now - deadline
                if late > RESYNC_AFTER:  # a stall: start the schedule anew, do not burst
                    self._resyncs += 1
                    base, k = now, 0
                self._run_commands()
                self._watch_clients(now)
                self._tick(now, late)
                k += 1
        except Exception as exc:  # pragma: no cover - a bug: stop safely, say why
            self._last_error = f"the loop stopped: {exc!r}"
            self._event(self._last_error)
        finally:
            self._shutdown()

    def _shutdown(self) -> None:
        self._failsafe("the rig stopped", tries=3)
        if self._recorder is not None:
            try:
                self._cmd_record_stop()
            except Exception as exc:  # pragma: no cover - best effort
                self._event(f"closing the recording failed: {exc}")
        while True:  # refuse what is still queued
            try:
                _, _, fut = self._commands.get_nowait()
            except queue.Empty:
                break
            fut.set_exception(RigCommandError("the rig stopped"))
        self._publish(force=True)

    def _watch_clients(self, now: float) -> None:
        if not self.require_client or self._clients > 0 or self._armed is False:
            return
        if now - self._detached_at >= self.grace and now >= self._next_failsafe:
            self._failsafe("no client is watching")

    def _failsafe(self, reason: str, tries: int = 3) -> bool:
        """Disarm; ``armed`` None (unknown) if no reply confirms it."""
        self._next_failsafe = time.monotonic() + 1.0
        for _ in range(tries):
            try:
                st = self.device.disarm()
            except DeviceError as exc:
                self._last_error = str(exc)
                continue
            if not st.armed:
                self._armed = False
                self._took(st)
                self._event(f"disarmed: {reason}")
                return True
        self._armed = None
        self._event(f"DISARM NOT CONFIRMED ({reason}): the device's state is unknown")
        return False

    def _took(self, st: DeviceState) -> None:
        """Record what a STATE reply says; note a disarm the device did by itself."""
        if self._armed and not st.armed:
            why = [f.name.lower() for f in (StateFlag.FELL, StateFlag.TIMEOUT) if f in st.flags]
            self._event(f"the device disarmed ({', '.join(why) or 'no reason given'})")
        self._armed = bool(st.armed)
        self._flags = int(st.flags)

    def _tick(self, now: float, late: float) -> None:
        tw, x = self.twin, self._x
        held = self._hold_until is not None and self._t < self._hold_until
        if self._hold_until is not None and not held:
            self._hold_until = None
        xdot = np.asarray(tw.plant.dynamics(x, self._u), dtype=np.float64)
        if held:
            xdot[:2] = 0.0
        m = self._sensors.sample(self._t, x.copy(), xdot, self._integral)
        t_req = time.monotonic()
        try:
            est = self.estimator.step(m)
            st: DeviceState | None = self.estimator.states.pop()
            rtt = time.monotonic() - t_req
        except DeviceError as exc:
            st, est, rtt = None, np.full(6, np.nan), math.nan
            self._link_errors += 1
            self._last_error = str(exc)
            self._failsafe(f"link failure: {exc}")
        if st is not None:
            self._took(st)
        u_dev = float(st.u) if st is not None and st.armed else 0.0
        self._u = float(tw.actuator(u_dev))
        armed = math.nan if self._armed is None else float(self._armed)
        flags = float(st.flags) if st is not None else math.nan
        self.telemetry.append((
            self._t, now - self._t0, x[0], est[0], x[1], est[1], x[2], m[9], est[3], self._u,
            u_dev, armed, flags, float(held), late, rtt,
        ))  # fmt: skip
        self.lateness.add(max(late, 0.0))
        if late > self.dt:
            self._overruns += 1
        if self._recorder is not None:
            self._record_tick(m, x, held)
        self._advance(held)
        self._publish()

    def _record_tick(self, m: np.ndarray, x: np.ndarray, held: bool) -> None:
        """The twin's raw IMU sample and its true state, into the recording."""
        try:
            self._recorder.imu(t_sample=self._t, wheel_speed=float(m[9]), acc=m[0:3],
                               acc2=m[3:6], gyr=m[6:9])  # fmt: skip
        except Exception as exc:  # pragma: no cover - the recording is not the loop
            self._last_error = f"recorder: {exc}"
        self._note("twin", {"t": self._t, "theta": float(x[0]), "rate": float(x[1]),
                            "wheel": float(x[2]), "u": self._u, "held": held})  # fmt: skip

    def _advance(self, held: bool) -> None:
        """Integrate the plant over one sensor period with the input held."""
        sub = self.twin.timing.substeps
        h = self.dt / sub
        x = self._x
        integral = np.zeros_like(x)
        for _ in range(sub):
            x_new = np.asarray(self._step(x, self._u, h, 1), dtype=np.float64)
            if held:
                x_new[0], x_new[1] = x[0], 0.0
            elif abs(x_new[0]) >= self.fall_angle:  # at rest on the stop
                x_new[0] = math.copysign(self.fall_angle, x_new[0])
                x_new[1] = 0.0 if x_new[1] * x_new[0] > 0 else x_new[1]
            integral += 0.5 * h * (x + x_new)
            x = x_new
        self._x, self._integral = x, integral
        self._t += self.dt

    # ------------------------------------------------------------------ status
    def _check_tilt(self, tilt_deg: float) -> None:
        v = float(tilt_deg)
        limit = math.degrees(self.fall_angle)
        if not (math.isfinite(v) and abs(v) < limit):
            raise RigCommandError(f"tilt_deg must be finite and within +-{limit:g} deg; got {v!r}")

    def _event(self, text: str) -> None:
        self._events.append((round(time.monotonic() - self._t0, 3), text))
        self._note("event", {"text": text})

    def _note(self, kind: str, data: dict[str, Any]) -> None:
        if self._recorder is not None:
            try:
                self._recorder.note(kind, data)
            except Exception as exc:  # pragma: no cover - the recording is not the loop
                self._last_error = f"recorder: {exc}"

    def _publish(self, force: bool = False) -> None:
        """Refresh the status snapshot (10 times a second)."""
        n = self.telemetry.count
        if not force and n % 10:
            return
        dev = self.device
        stats = getattr(dev, "stats", None)
        latency = getattr(dev, "latency", None)
        recent = self.telemetry.last(100)
        wall = self.telemetry.column(recent, "wall")
        params = self.estimator.params
        snap = {
            "device": self.name,
            "armed": self._armed,
            "mode": Mode(self.estimator.mode).name.lower(),
            "flags": self._flags,
            "held": self._hold_until is not None,
            "t": self._t,
            "ticks": n,
            "clients": self._clients,
            "running": not self._stop.is_set(),
            "sensor_dt": self.dt,
            "fall_angle": self.fall_angle,
            "params": asdict(params) if params is not None else None,
            "K": np.asarray(self.K, dtype=float).ravel().tolist(),
            "u_max": float(self.u_max),
            "recording": None if self._record_path is None else str(self._record_path),
            "link_errors": self._link_errors,
            "last_error": self._last_error,
            "lateness": self.lateness.as_dict(),
            "jitter_s": float(np.std(np.diff(wall))) if len(wall) > 2 else math.nan,
            "resyncs": self._resyncs,
            "overruns": self._overruns,
            "link": stats.as_dict() if stats is not None else {},
            "rtt": latency.as_dict() if latency is not None else {},
            "events": list(self._events),
        }
        with self._lock:
            self._snapshot = snap

    def status(self) -> dict[str, Any]:
        """The rig's state, refreshed 10 times a second (SI units; JSON-ready but NaN).

        Returns
        -------
        dict
            ``armed`` (True, False, or None: unknown), ``mode``, ``held``, ``t`` (s),
            ``ticks``, ``clients``, ``params`` (:class:`DeviceParams` fields), ``K``,
            ``u_max`` (V), ``recording`` (path or None), ``lateness`` and ``rtt``
            (:meth:`LatencyHistogram.as_dict`, s), ``jitter_s``, ``resyncs``, ``overruns``
            (ticks later than a period), ``link`` (the device's link counters), ``events``.
        """
        with self._lock:
            snap = dict(self._snapshot)
        snap["clients"] = self._clients
        return snap

    def describe(self) -> dict[str, Any]:
        """What a recording's header says about the session: device, twin, seed, columns."""
        return {
            "source": "poise.hardware.live",
            "device": self.name,
            "seed": self.seed,
            "sensor_dt": self.dt,
            "mode": Mode(self.estimator.mode).name.lower(),
            "twin": self.twin.describe(),
            "telemetry_columns": list(TELEMETRY_COLUMNS),
        }
