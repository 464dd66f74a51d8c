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

The body (:class:`~poise.sim.live_plant.LivePlant`): the rig starts with it held by "hand" at
``tilt_deg`` (it cannot fall; the estimator converges). ``place`` puts it at a tilt and holds
it (for ``hold_s`` seconds, or until ``release``); ``tap`` gives it a torque impulse. A body
that falls comes to rest on the stop at the preset's fall angle.

Safety:

- the rig starts disarmed, and arms only on an ``arm`` command with ``confirm=True`` (and, with
  ``require_client``, while at least one client is attached);
- when the last client detaches (:meth:`LiveRig.detach_client`) and none is back within
  ``grace`` seconds, the rig disarms; likewise when a SENSOR request fails
  (:class:`~poise.hardware.DeviceError`, :class:`~poise.hardware.DeviceTimeout`) and when it
  stops. A disarm that no reply confirms leaves :attr:`LiveRig.armed` ``None``: unknown.
"""

from __future__ import annotations

import contextlib
import math
import os
import queue
import sys
import threading
import time
from collections import deque
from concurrent.futures import Future
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from poise.hardware.device import Device, DeviceError
from poise.hardware.linkstats import LatencyHistogram
from poise.hardware.live_commands import (
    COMMANDS,
    RecorderFactory,
    RigCommandError,
    RigCommands,
    _default_recorder,
)
from poise.hardware.protocol import DeviceState, Mode, StateFlag
from poise.hardware.telemetry import TELEMETRY_COLUMNS, TelemetryBuffer
from poise.plants.base import ParameterError

__all__ = ["COMMANDS", "LiveRig", "RigCommandError"]

#: A tick later than this (s) re-bases the schedule instead of running the missed ticks.
RESYNC_AFTER = 0.25


def _raise_priority() -> None:
    """Nice −10 for the calling thread (Linux; needs CAP_SYS_NICE, else left as it is): the
    loop's ticks start on time under load from a browser on the same machine."""
    setpriority = getattr(os, "setpriority", None)
    if setpriority is None or not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError):
        setpriority(os.PRIO_PROCESS, threading.get_native_id(), -10)


class LiveRig(RigCommands):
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
        from poise.sim.live_plant import LivePlant
        from poise.sim.twin import DigitalTwin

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
        self.telemetry = TelemetryBuffer(capacity)
        self.record_dir = Path.cwd() if record_dir is None else Path(record_dir)
        self._recorder_factory = recorder or _default_recorder
        try:
            self.plant = LivePlant(tw, self.seed, tilt_deg)
        except ParameterError as exc:
            raise RigCommandError(str(exc)) from None
        sensors = self.plant.sensors
        self.estimator = FirmwareEstimator(
            device, sensors.imu1, sensors.imu2,
            calibrated=tw.config.calibration == "calibrated", mode=mode,
            params=sil_params(tw.mu, self.dt),
        )  # fmt: skip
        try:  # the gains the device runs (GET_GAINS); the header's if it cannot say
            g = device.get_gains()
            self.K, self.u_max = np.array(g.K), g.u_max
        except DeviceError:
            self.K, self.u_max = _default_gains()
        self._armed: bool | None = False
        self._flags = 0
        self._clients = 0
        self._detached_at = time.monotonic()
        self._next_failsafe = 0.0
        #: Why a disarm is still owed (a failsafe no reply confirmed), retried every second.
        self._disarm_due: str | None = None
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
        self._publish(force=True)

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

    # ------------------------------------------------------------------ loop
    def _run(self) -> None:
        _raise_priority()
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
                self._watch(now)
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

    def _watch(self, now: float) -> None:
        """Retry an owed disarm; disarm when no client has watched for :attr:`grace` s."""
        if self._disarm_due is not None and now >= self._next_failsafe:
            self._failsafe(self._disarm_due, tries=1)
            return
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
                self._disarm_due = None
                self._event(f"disarmed: {reason}")
                return True
        self._armed = None
        if self._disarm_due is None:
            self._event(f"DISARM NOT CONFIRMED ({reason}): the device's state is unknown")
        self._disarm_due = reason
        return False

    def _took(self, st: DeviceState) -> None:
        """Record what a STATE reply says; note a disarm the device did by itself."""
        if self._armed and not st.armed:
            why = [f.name.lower() for f in (StateFlag.FELL, StateFlag.TIMEOUT) if f in st.flags]
            self._event(f"the device disarmed ({', '.join(why) or 'no reason given'})")
        self._armed = bool(st.armed)
        self._flags = int(st.flags)

    def _tick(self, now: float, late: float) -> None:
        plant = self.plant
        t, x, held = plant.t, plant.x, plant.held
        m = plant.sample()
        t_req = time.monotonic()
        try:
            est = self.estimator.step(m)
            st: DeviceState | None = self.estimator.states.pop()
            rtt = time.monotonic() - t_req
        except DeviceError as exc:
            st, est, rtt = None, np.full(6, np.nan), math.nan
            self._link_errors += 1
            self._last_error = str(exc)
            self._armed = None
            if self._disarm_due is None or now >= self._next_failsafe:
                self._failsafe(f"link failure: {exc}")
        if st is not None:
            self._took(st)
            if self._disarm_due is not None:  # the link answers again: disarm now
                self._failsafe(self._disarm_due, tries=1)
        u_dev = float(st.u) if st is not None and st.armed else 0.0
        plant.advance(u_dev)  # the device's command over the next period; 0 V unless armed
        armed = math.nan if self._armed is None else float(self._armed)
        flags = float(st.flags) if st is not None else math.nan
        self.telemetry.append((
            t, now - self._t0, x[0], est[0], x[1], est[1], x[2], m[9], est[3], plant.u,
            u_dev, armed, flags, float(held), late, rtt,
        ))  # fmt: skip
        self.lateness.add(max(late, 0.0))
        if late > self.dt:
            self._overruns += 1
        if self._recorder is not None:
            self._record_tick(t, m, x, held)
        self._publish()

    def _record_tick(self, t: float, m: np.ndarray, x: np.ndarray, held: bool) -> None:
        """The twin's raw IMU sample and its true state, into the recording."""
        try:
            self._recorder.imu(t_sample=t, wheel_speed=float(m[9]), acc=m[0:3],
                               acc2=m[3:6], gyr=m[6:9])  # fmt: skip
        except Exception as exc:  # pragma: no cover - the recording is not the loop
            self._last_error = f"recorder: {exc}"
        self._note("twin", {"t": t, "theta": float(x[0]), "rate": float(x[1]),
                            "wheel": float(x[2]), "u": self.plant.u, "held": held})  # fmt: skip

    # ------------------------------------------------------------------ status
    def _event(self, text: str) -> None:
        self._events.append((round(time.monotonic() - self._t0, 3), text))
        self._note("event", {"text": text})
        self._publish(force=True)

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
            "held": self.plant.held,
            "t": self.plant.t,
            "ticks": n,
            "clients": self._clients,
            "running": not self._stop.is_set(),
            "sensor_dt": self.dt,
            "fall_angle": self.plant.fall_angle,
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
