"""The commands of a live bench session (:class:`poise.hardware.live.LiveRig`).

:class:`RigCommands` is the half of :class:`~poise.hardware.live.LiveRig` that takes commands:
:meth:`RigCommands.submit` checks a command's name and arguments at once and queues it; the
rig's loop thread runs the queue between two ticks (:meth:`RigCommands._run_commands`), so
only that thread talks to the device. A command the rig or the device refuses resolves its
future with a :class:`RigCommandError`; one whose request got no reply (a link failure) also
disarms the rig.

Commands (:data:`COMMANDS`): ``arm`` (only with ``confirm=True``, and with a client attached
when the rig requires one), ``disarm``, ``place`` / ``release`` / ``tap`` (the twin's body),
``set_mode``, ``set_params`` and ``set_gains`` (the LQR law's K and u_max; disarmed only, as
the firmware requires), ``reset_device``,
``record_start`` / ``record_stop`` (a :class:`poise.io.run_file.Recorder` on the device).
"""

from __future__ import annotations

import queue
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import asdict, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from poise.errors import PoiseError
from poise.hardware.device import DeviceError
from poise.hardware.protocol import DeviceGains, DeviceParams, Mode

__all__ = ["COMMANDS", "RigCommandError", "RigCommands", "RecorderFactory"]

#: Commands :meth:`LiveRig.submit` accepts, with their keyword arguments.
COMMANDS = {
    "arm": ("confirm",),
    "disarm": (),
    "place": ("tilt_deg", "hold_s"),
    "release": (),
    "tap": ("impulse",),
    "set_mode": ("mode",),
    "set_params": tuple(f.name for f in fields(DeviceParams)),
    "set_gains": tuple(f.name for f in fields(DeviceGains)),
    "reset_device": (),
    "record_start": ("name",),
    "record_stop": (),
}
RecorderFactory = Callable[[Path, dict[str, Any]], Any]


class RigCommandError(PoiseError):
    """A command the rig or the device refused (the message says why)."""


def _default_recorder(path: Path, meta: dict[str, Any]) -> Any:
    try:
        from poise.io.run_file import Recorder
    except ImportError as exc:
        raise RigCommandError(f"recording needs poise.io.run_file: {exc}") from None
    return Recorder(path, meta=meta)


class RigCommands:
    """Command queue and handlers; mixed into :class:`~poise.hardware.live.LiveRig` (which
    provides the device, the estimator, the plant, the recorder slots and the safety
    helpers)."""

    _commands: queue.Queue[tuple[str, dict[str, Any], Future[Any]]]
    _disarm_due: str | None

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
            except (PoiseError, ValueError, TypeError) as exc:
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
        self._disarm_due = None
        self._event("armed")
        return {"armed": st.armed}

    def _cmd_disarm(self) -> dict[str, Any]:
        st = self.device.disarm()
        if not st.armed:
            self._armed, self._disarm_due = False, None
        self._took(st)
        self._event("disarmed")
        return {"armed": st.armed}

    def _cmd_place(self, tilt_deg: float = 3.0, hold_s: float | None = None) -> dict[str, Any]:
        self.plant.place(tilt_deg, hold_s)
        self._event(f"body placed at {float(tilt_deg):g} deg")
        return {"tilt_deg": float(tilt_deg), "hold_s": hold_s}

    def _cmd_release(self) -> dict[str, Any]:
        self.plant.release()
        self._event("body released")
        return {}

    def _cmd_tap(self, impulse: float = 2e-3) -> dict[str, Any]:
        self.plant.tap(impulse)
        self._event(f"tap {float(impulse) * 1e3:g} mN*m*s")
        return {"impulse": float(impulse)}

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

    def _cmd_set_gains(self, **values: float) -> dict[str, Any]:
        self._disarmed_only("set_gains")
        new = replace(
            DeviceGains.from_k(self.K, self.u_max), **{k: float(v) for k, v in values.items()}
        )
        try:
            stored = self.device.set_gains(new)
        except DeviceError as exc:
            if exc.report is not None:
                raise RigCommandError(f"the device refused the gains: {exc}") from None
            raise
        except PoiseError as exc:  # not finite: refused before it is sent
            raise RigCommandError(str(exc)) from None
        self.K, self.u_max = np.array(stored.K), stored.u_max
        self._event(f"LQR gains uploaded: K = {list(stored.K)}, |u| <= {stored.u_max:g} V")
        return asdict(stored)

    def _cmd_reset_device(self) -> dict[str, Any]:
        self.estimator.reset()  # RESET (disarms), SET_MODE, SET_PARAMS: all answered
        self._armed, self._disarm_due = False, None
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
