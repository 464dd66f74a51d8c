"""Replay a recorded run (:mod:`poise.io.run_file`) into a device and compare the replies.

The host → device bytes of the recording are sent again at their recorded times scaled by
``speed`` (0: as fast as the device answers). Each recorded TX record (a *chunk*: one frame,
a pipelined batch, noise) is followed by as many replies as it held frames (the protocol's
"every frame gets exactly one reply"), and those are compared, in order, with the replies
recorded after the same chunk: per STATE field the largest ``|Δ|``, and how many replies
differ at all (type, tag, payload bytes).

Two ways of sending:

* ``"raw"`` (pipe devices: the Python model, the simavr firmware): each chunk's bytes exactly
  as recorded, line noise and corrupt frames included;
* ``"frames"`` (a serial board: one frame in flight): each decoded frame re-encoded
  (:meth:`~poise.hardware.protocol.Frame.encode`, same type, tag and payload) and sent alone;
  corrupt frames and noise are not re-sent (counted in ``not_resent``).

Safety: ARM frames are sent only with ``allow_arm`` (skipped, and counted, otherwise).
A run recorded from ``virtual`` or ``simavr`` and replayed on a fresh device of the same
kind gives the same replies byte for byte (the SENSOR inputs are the recorded ones: the loop
is open).
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from poise.hardware.base import Device, DeviceError, DeviceTimeout
from poise.hardware.protocol import DeviceState, Frame, FrameError, MsgType

if TYPE_CHECKING:
    from poise.io.run_timeline import LinkEvent, Run

__all__ = ["ReplayResult", "replay_run", "STATE_FIELDS"]

#: STATE fields compared with a ``|Δ|`` (rad, rad/s, rad/s, rad, V).
STATE_FIELDS = ("theta", "bias", "rate", "theta_acc", "u")
_DISCRETE = ("seq", "armed", "mode", "flags", "cycles_angle", "cycles_filter", "cycles_control")


@dataclass
class ReplayResult:
    """What a replay sent and how the replies compare with the recorded ones.

    Attributes
    ----------
    chunks : int
        TX records replayed.
    requests : int
        Frames (and dropped frames) in them.
    sent : int
        Frames sent (raw mode: all requests whose chunk was sent).
    skipped_arm : int
        ARM frames not sent (``allow_arm`` False).
    not_resent : int
        Corrupt frames not re-sent (frames mode).
    recorded_replies, replayed_replies : int
        Replies in the recording, and received now.
    missing : int
        Requests sent whose reply did not come (timeout).
    paired : int
        Requests with both a recorded and a replayed reply.
    identical : int
        Of those, replies equal byte for byte (type, tag, payload).
    type_mismatches : int
        Paired replies of different types (or one corrupt).
    states : int
        Paired STATE replies.
    max_abs : dict of str to float
        Per field of :data:`STATE_FIELDS`, the largest ``|Δ|`` (rad, rad/s, V) over the
        paired states (0 when none; inf when one side is non-finite and the other is not).
    mismatches : dict of str to int
        Per field (:data:`STATE_FIELDS` and the discrete ones: seq, armed, mode, flags, cycle
        counts), the paired states where it differs.
    elapsed : float
        Wall time of the replay in s.
    recorded_duration : float
        Host time from the first to the last replayed chunk in the recording, s.
    replayed : list of DeviceState
        The STATE replies received, in order.
    """

    chunks: int = 0
    requests: int = 0
    sent: int = 0
    skipped_arm: int = 0
    not_resent: int = 0
    recorded_replies: int = 0
    replayed_replies: int = 0
    missing: int = 0
    paired: int = 0
    identical: int = 0
    type_mismatches: int = 0
    states: int = 0
    max_abs: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STATE_FIELDS, 0.0))
    mismatches: dict[str, int] = field(
        default_factory=lambda: dict.fromkeys((*STATE_FIELDS, *_DISCRETE), 0)
    )
    elapsed: float = 0.0
    recorded_duration: float = 0.0
    replayed: list[DeviceState] = field(default_factory=list, repr=False)

    @property
    def equal(self) -> bool:
        """Every paired reply identical, none missing, as many replies as recorded."""
        return (
            self.missing == 0
            and self.identical == self.paired
            and self.replayed_replies == self.recorded_replies
        )

    def as_dict(self) -> dict[str, Any]:
        """The counts as a JSON-ready dict (without the replayed states)."""
        d = {k: v for k, v in self.__dict__.items() if k != "replayed"}
        d["equal"] = self.equal
        return d


def _pairs(run: Run) -> list[tuple[int, list[LinkEvent], list[LinkEvent]]]:
    """Per TX chunk: its index, its TX events, the RX events recorded before the next one."""
    tx_chunks = [i for i, c in enumerate(run.chunks) if c.kind == 1]
    by_chunk: dict[int, list[LinkEvent]] = {i: [] for i in tx_chunks}
    rx_after: dict[int, list[LinkEvent]] = {i: [] for i in tx_chunks}
    owner = -1
    events = iter(run.events)
    pending = next(events, None)
    for ci, c in enumerate(run.chunks):
        if c.kind == 1:
            owner = ci
        while pending is not None and pending.chunk == ci:
            if pending.direction == "tx":
                by_chunk[ci].append(pending)
            elif owner >= 0:
                rx_after[owner].append(pending)
            pending = next(events, None)
    return [(i, by_chunk[i], rx_after[i]) for i in tx_chunks]


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


def _compare(res: ReplayResult, old: LinkEvent, new: Frame | FrameError) -> None:
    res.paired += 1
    f = old.frame
    if f is None or isinstance(new, FrameError):
        if f is None and isinstance(new, FrameError):
            res.identical += 1  # both corrupt
        else:
            res.type_mismatches += 1
        return
    if f.type == new.type and f.tag == new.tag and f.payload == new.payload:
        res.identical += 1
    if f.type != new.type:
        res.type_mismatches += 1
        return
    if f.type != MsgType.STATE:
        return
    try:
        a, b = DeviceState.from_payload(f.payload), DeviceState.from_payload(new.payload)
    except FrameError:
        res.type_mismatches += 1
        return
    res.states += 1
    for name in STATE_FIELDS:
        x, y = float(getattr(a, name)), float(getattr(b, name))
        if not _same(x, y):
            res.mismatches[name] += 1
            d = abs(x - y)
            res.max_abs[name] = max(res.max_abs[name], d if math.isfinite(d) else math.inf)
    for name in _DISCRETE:
        if getattr(a, name) != getattr(b, name):
            res.mismatches[name] += 1


def _read_reply(device: Device) -> Frame | FrameError | None:
    try:
        return device.read_event()
    except DeviceTimeout:
        return None


def replay_run(
    run: Run,
    device: Device,
    *,
    speed: float = 1.0,
    allow_arm: bool | None = None,
    mode: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> ReplayResult:
    """Send ``run``'s host → device traffic to ``device`` and compare the replies.

    Parameters
    ----------
    run : Run
        A decoded recording (:func:`poise.io.run_file.read_run`).
    device : Device
        An open device; a fresh one (or just reset) for a faithful replay.
    speed : float, default 1.0
        Time scale: 1 the recorded timing, 2 twice as fast, 0 (or inf) as fast as possible.
    allow_arm : bool, optional
        Send the recording's ARM frames (False: skip them; the replies then differ). Default:
        True for the Python model and the simavr firmware, False for any other device (a real
        board is never armed unless asked).
    mode : {"raw", "frames"}, optional
        How to send (module docstring); default ``"frames"`` for a device that keeps one
        frame in flight (``device.chunk == 1``, a serial board), else ``"raw"``.
    progress : callable, optional
        ``progress(done, total)`` after each chunk.

    Returns
    -------
    ReplayResult

    Raises
    ------
    ValueError
        A negative or NaN ``speed``, or an unknown ``mode``.
    DeviceError
        The recording's protocol version is not the host's (its frames would not decode).
    """
    from poise.hardware import protocol

    if not (speed >= 0):
        raise ValueError(f"speed must be >= 0 (0: as fast as possible); got {speed}")
    mode = mode or ("frames" if getattr(device, "chunk", 0) == 1 else "raw")
    if mode not in ("raw", "frames"):
        raise ValueError(f"mode must be 'raw' or 'frames'; got {mode!r}")
    ours = int(getattr(protocol, "PROTOCOL_VERSION", 1))
    if run.header.protocol_version != ours:
        raise DeviceError(
            f"{run.path}: recorded with frame protocol version {run.header.protocol_version}; "
            f"this poise speaks version {ours}, so its frames cannot be replayed"
        )
    if allow_arm is None:
        from poise.hardware.device import SimulatedDevice, VirtualDevice

        allow_arm = isinstance(device, VirtualDevice | SimulatedDevice)
    plan = _pairs(run)
    res = ReplayResult(chunks=len(plan))
    if not plan:
        return res
    t_first = run.chunks[plan[0][0]].t
    res.recorded_duration = run.chunks[plan[-1][0]].t - t_first
    scale = 0.0 if speed == 0 or math.isinf(speed) else 1.0 / speed
    t0 = time.monotonic()
    for done, (ci, tx, rx) in enumerate(plan, 1):
        chunk = run.chunks[ci]
        if scale:
            delay = (chunk.t - t_first) * scale - (time.monotonic() - t0)
            if delay > 0:
                time.sleep(delay)
        res.requests += len(tx)
        res.recorded_replies += len(rx)
        has_arm = any(e.frame is not None and e.frame.type == MsgType.ARM for e in tx)
        replies: list[Frame | FrameError | None] = []
        skipped = [False] * len(tx)
        if mode == "raw" and (allow_arm or not has_arm):
            device.write_raw(chunk.payload)
            res.sent += len(tx)
            replies = [_read_reply(device) for _ in tx]
        else:
            for k, e in enumerate(tx):
                if e.frame is None or (e.frame.type == MsgType.ARM and not allow_arm):
                    skipped[k] = True
                    if e.frame is None:
                        res.not_resent += 1
                    else:
                        res.skipped_arm += 1
                    replies.append(None)
                    continue
                device.write_raw(e.frame.encode())
                res.sent += 1
                replies.append(_read_reply(device))
        for k, new in enumerate(replies):
            if new is None:
                res.missing += 0 if skipped[k] else 1
                continue
            res.replayed_replies += 1
            if isinstance(new, Frame) and new.type == MsgType.STATE:
                with contextlib.suppress(FrameError):
                    res.replayed.append(DeviceState.from_payload(new.payload))
            if k < len(rx):
                _compare(res, rx[k], new)
        if progress is not None:
            progress(done, len(plan))
    res.elapsed = time.monotonic() - t0
    return res
