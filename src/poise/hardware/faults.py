"""Faults on a serial link, on purpose: noise, bit flips, lost, late, duplicated replies.

:class:`FaultyLink` garbles the bytes of each direction with seeded, independent faults
(:class:`LinkFaults`). :class:`FaultyDevice` is a :class:`~poise.hardware.Device` on the
firmware's Python model behind such a link, which also keeps the truth (every reply the model
sent, by tag); :func:`fuzz_link` drives many random request streams through one and counts
every state the host reported that the device did not (the link's promise: a state is right or
reported as unknown, never wrong). The same :class:`FaultyLink` garbles a pty
(:class:`~poise.hardware.PtyFirmwareServer` ``mangle`` / ``garble``) to test
:class:`~poise.hardware.SerialDevice` with real timeouts.

Example
-------
>>> report = fuzz_link(1000, LinkFaults.harsh(), seed=1)   # doctest: +SKIP
>>> report.wrong
0
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import ArrayLike

from poise.hardware.base import Device, DeviceError, DeviceTimeout
from poise.hardware.protocol import (
    START,
    DeviceParams,
    Frame,
    FrameDecoder,
    MsgType,
    SensorSample,
)
from poise.hardware.virtual import FirmwareModel

__all__ = [
    "LinkFaults", "FaultyLink", "FaultyDevice", "FuzzReport", "fuzz_link", "fuzz_serial",
]  # fmt: skip

#: The noise the issue names: a start byte, the STATE type and zeros (it swallows the next
#: frame's start byte as its CRC).
FRAME_LIKE_NOISE = bytes((START, MsgType.STATE, 0, 0, 0))


@dataclass(frozen=True)
class LinkFaults:
    """Probabilities of each fault, per write (host → device) or per reply chunk (device → host).

    Attributes
    ----------
    noise_tx, noise_rx : float
        A burst of noise bytes before the data (random bytes, a third of them start bytes, or
        :data:`FRAME_LIKE_NOISE`).
    flip_tx, flip_rx : float
        One bit flipped somewhere in the data.
    drop_rx : float
        The reply chunk lost entirely.
    truncate_rx : float
        The chunk cut at a random byte (the rest lost).
    delay_rx : float
        The chunk held back past the host's timeout: it arrives with the next exchange
        (before or after that exchange's own reply).
    duplicate_rx : float
        The chunk sent twice.
    burst : int
        Longest noise burst in bytes.
    """

    noise_tx: float = 0.0
    noise_rx: float = 0.0
    flip_tx: float = 0.0
    flip_rx: float = 0.0
    drop_rx: float = 0.0
    truncate_rx: float = 0.0
    delay_rx: float = 0.0
    duplicate_rx: float = 0.0
    burst: int = 12

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "burst":
                if int(v) < 1:
                    raise ValueError(f"burst must be >= 1 byte; got {v}")
            elif not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise ValueError(f"{f.name} must be a probability in [0, 1]; got {v}")

    @classmethod
    def harsh(cls) -> LinkFaults:
        """Every fault at once, a few percent each (about one exchange in four is hit)."""
        return cls(
            noise_tx=0.04, noise_rx=0.04, flip_tx=0.02, flip_rx=0.02, drop_rx=0.02,
            truncate_rx=0.02, delay_rx=0.04, duplicate_rx=0.02,
        )  # fmt: skip


class FaultyLink:
    """Apply :class:`LinkFaults` to the bytes of each direction (seeded).

    Parameters
    ----------
    faults : LinkFaults
        What to do, how often.
    seed : int or numpy.random.Generator, default 0
        Random source.
    """

    def __init__(self, faults: LinkFaults, seed: int | np.random.Generator = 0) -> None:
        self.faults = faults
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self._held = b""
        #: Faults applied so far, by name.
        self.applied: dict[str, int] = {}

    def _hit(self, name: str) -> bool:
        p = getattr(self.faults, name)
        if p > 0.0 and self.rng.random() < p:
            self.applied[name] = self.applied.get(name, 0) + 1
            return True
        return False

    def _noise(self) -> bytes:
        if self.rng.random() < 0.3:
            return FRAME_LIKE_NOISE
        n = int(self.rng.integers(1, self.faults.burst + 1))
        b = self.rng.integers(0, 256, n, dtype=np.uint8)
        b[self.rng.random(n) < 1 / 3] = START
        return b.tobytes()

    def _flip(self, data: bytes) -> bytes:
        if not data:
            return data
        b = bytearray(data)
        b[int(self.rng.integers(len(b)))] ^= 1 << int(self.rng.integers(8))
        return bytes(b)

    def to_device(self, data: bytes) -> bytes:
        """The host's bytes as the device receives them.

        Parameters
        ----------
        data : bytes
            What the host wrote.
        """
        if self._hit("flip_tx"):
            data = self._flip(data)
        if self._hit("noise_tx"):
            data = self._noise() + data
        return data

    def to_host(self, data: bytes) -> bytes:
        """The device's bytes as the host receives them (a held-back chunk comes out here).

        Parameters
        ----------
        data : bytes
            What the device sent in one exchange.
        """
        held, self._held = self._held, b""
        if data:
            if self._hit("drop_rx"):
                data = b""
            elif self._hit("delay_rx"):
                self._held, data = data, b""
            else:
                if self._hit("truncate_rx"):
                    data = data[: int(self.rng.integers(len(data)))]
                if self._hit("flip_rx"):
                    data = self._flip(data)
                if self._hit("duplicate_rx"):
                    data = data + data
        if self._hit("noise_rx"):
            data = self._noise() + data
        if held:  # the late chunk arrives before or after this exchange's own bytes
            data = held + data if self.rng.random() < 0.5 else data + held
        return data


class FaultyDevice(Device):
    """The firmware's Python model behind a :class:`FaultyLink`; it keeps the truth.

    Reading returns what the link delivered, at once (a reply that is not there is a timeout:
    no real time passes).

    Parameters
    ----------
    faults : LinkFaults
        The link's faults.
    seed : int, default 0
        Seeds the link.
    K : array_like, shape (1, 3), optional
        LQR gain of the model (default the firmware's header).
    u_max : float, optional
        Input limit in V.
    """

    def __init__(
        self,
        faults: LinkFaults,
        seed: int = 0,
        K: ArrayLike | None = None,
        u_max: float | None = None,
    ) -> None:
        from poise.hardware.device import _default_gains

        super().__init__(timeout=0.0)
        if K is None or u_max is None:
            dk, du = _default_gains()
            K = dk if K is None else K
            u_max = du if u_max is None else u_max
        self.model = FirmwareModel(K, float(u_max))
        self.link = FaultyLink(faults, seed)
        self._out = b""
        self._truth = FrameDecoder()
        #: The last reply the model sent for each tag (the truth a matched reply must equal).
        self.sent: dict[int, Frame] = {}

    def _write(self, data: bytes) -> None:
        out = self.model.feed(self.link.to_device(data))
        for ev in self._truth.feed(out):
            if isinstance(ev, Frame):
                self.sent[ev.tag] = ev
        self._out += self.link.to_host(out)

    def _read(self, timeout: float) -> bytes:
        data, self._out = self._out, b""
        if not data:
            raise DeviceTimeout("the faulty link delivered nothing")
        return data


@dataclass
class FuzzReport:
    """What :func:`fuzz_link` saw.

    Attributes
    ----------
    streams, requests, frames : int
        Streams run, requests made (a pipelined batch is one) and request frames sent.
    confirmed : int
        Requests answered with a state or parameters (checked against the truth).
    unknown : int
        Requests that ended in :class:`DeviceTimeout` or a lost reply (state unknown).
    refused : int
        Requests the device refused with an ERROR reply (matched by tag).
    wrong : int
        States or parameters reported that the device did not send for that request, and
        :attr:`~poise.hardware.Device.armed` values that disagree with the device: must be 0.
    faults : dict
        Faults the link applied, by name.
    stats : dict
        The hosts' link counters, summed.
    examples : list of str
        The first few wrong reports, described.
    """

    streams: int = 0
    requests: int = 0
    frames: int = 0
    confirmed: int = 0
    unknown: int = 0
    refused: int = 0
    wrong: int = 0
    faults: dict[str, int] = field(default_factory=dict)
    stats: dict[str, int] = field(default_factory=dict)
    examples: list[str] = field(default_factory=list)

    def _end_stream(self, link: FaultyLink, dev: Device) -> None:
        """Count a finished stream: the faults its link applied, its host's counters."""
        self.streams += 1
        for name, v in link.applied.items():
            self.faults[name] = self.faults.get(name, 0) + v
        for name, v in dev.stats.as_dict().items():
            self.stats[name] = self.stats.get(name, 0) + v

    def _wrong(self, what: str) -> None:
        self.wrong += 1
        if len(self.examples) < 10:
            self.examples.append(what)


_G = 9.80665


def _sample(rng: np.random.Generator) -> SensorSample:
    th = float(rng.normal(0.0, 0.2))
    return SensorSample(
        float(rng.normal(0.0, 0.5)), _G * math.sin(th), _G * math.cos(th),
        _G * math.sin(th), _G * math.cos(th), float(rng.normal(0.0, 10.0)),
    )  # fmt: skip


class _TruthSpy:
    """Wraps a model's ``feed``: the last reply it sent for each tag (a pty-served model)."""

    def __init__(self, model: FirmwareModel) -> None:
        self.model = model
        self.sent: dict[int, Frame] = {}
        self._dec = FrameDecoder()
        self._feed = model.feed
        model.feed = self.feed  # type: ignore[method-assign]

    def feed(self, data: bytes) -> bytes:
        out = self._feed(data)
        for ev in self._dec.feed(out):
            if isinstance(ev, Frame):
                self.sent[ev.tag] = ev
        return out


def _one_request(
    dev: Device, truth: FaultyDevice | _TruthSpy, rng: np.random.Generator, rep: FuzzReport
) -> None:
    k = int(rng.integers(9))
    first = dev._tag % 255 + 1
    n = 1
    try:
        if k <= 2:
            out: object = dev.sensor(_sample(rng))
        elif k == 3:
            n = int(rng.integers(2, 9))
            out = dev.run([_sample(rng) for _ in range(n)])
        elif k == 4:
            out = dev.arm()
        elif k == 5:
            out = dev.disarm()
        elif k == 6:
            out = dev.get_state()
        elif k == 7:
            out = dev.set_mode(("kalman", "complementary")[int(rng.integers(2))])
        else:
            out = dev.get_params()
    except DeviceTimeout:
        rep.unknown += 1
        if dev.armed is not None:
            rep._wrong(f"after a timeout armed={dev.armed} instead of unknown")
        return
    except DeviceError as exc:
        if exc.report is None:
            rep.unknown += 1  # a reply lost in a batch, or a malformed one
            if dev.armed is not None and dev.armed != truth.model.armed:
                rep._wrong(f"after {exc} armed={dev.armed}, the device {truth.model.armed}")
        else:
            rep.refused += 1
            if dev.armed is not None and dev.armed != truth.model.armed:
                rep._wrong(f"after {exc.report} armed={dev.armed}, device {truth.model.armed}")
        return
    finally:
        rep.requests += 1
        rep.frames += n
    rep.confirmed += 1
    replies = out if isinstance(out, list) else [out]
    for i, got in enumerate(replies):
        tag = (first - 1 + i) % 255 + 1
        sent = truth.sent.get(tag)
        kind = MsgType.PARAMS if isinstance(got, DeviceParams) else MsgType.STATE
        if sent is None or sent.type != kind:
            rep._wrong(f"tag {tag}: reported {got}, the device sent {sent}")
            continue
        want = type(got).from_payload(sent.payload)  # type: ignore[attr-defined]
        if got != want:
            rep._wrong(f"tag {tag}: reported {got}, the device sent {want}")
    if dev.armed is not None and dev.armed != truth.model.armed:
        rep._wrong(f"armed={dev.armed} reported, the device is armed={truth.model.armed}")


def fuzz_link(
    n_streams: int,
    faults: LinkFaults | None = None,
    *,
    seed: int = 0,
    requests_per_stream: int = 16,
    progress: object | None = None,
) -> FuzzReport:
    """Random request streams through :class:`FaultyDevice`; count the wrong states reported.

    Each stream is a fresh device (disarmed, the model's defaults) and up to
    ``requests_per_stream`` random requests: SENSOR samples (single and pipelined batches),
    ARM, DISARM, GET_STATE, SET_MODE, GET_PARAMS. Every confirmed reply is compared with what
    the model sent for that request's tag, and :attr:`~poise.hardware.Device.armed` with the
    model's own flag.

    Parameters
    ----------
    n_streams : int
        Streams to run.
    faults : LinkFaults, optional
        Default :meth:`LinkFaults.harsh`.
    seed : int, default 0
        Seeds the streams (stream ``i`` uses ``seed + i`` for its link).
    requests_per_stream : int, default 16
        Requests per stream.
    progress : callable, optional
        ``progress(done)`` called every 1000 streams.

    Returns
    -------
    FuzzReport
    """
    faults = LinkFaults.harsh() if faults is None else faults
    rng = np.random.default_rng(seed)
    rep = FuzzReport()
    for i in range(int(n_streams)):
        dev = FaultyDevice(faults, seed=seed + 1 + i)
        for _ in range(requests_per_stream):
            _one_request(dev, dev, rng, rep)
        rep._end_stream(dev.link, dev)
        if progress is not None and (i + 1) % 1000 == 0:
            progress(i + 1)  # type: ignore[operator]
    return rep


def fuzz_serial(
    n_streams: int,
    faults: LinkFaults | None = None,
    *,
    seed: int = 0,
    requests_per_stream: int = 16,
    timeout: float = 0.02,
    progress: object | None = None,
) -> FuzzReport:
    """As :func:`fuzz_link`, through :class:`~poise.hardware.SerialDevice` on a pty (POSIX).

    The firmware's model is served on a pseudo-terminal
    (:class:`~poise.hardware.PtyFirmwareServer`) whose bytes the :class:`FaultyLink` garbles
    both ways, so the serial host's own reading, timeouts (real, ``timeout`` s) and input
    flushing are in the loop. Each stream opens the port on a fresh model (faults start once
    it is open).

    Parameters
    ----------
    n_streams : int
        Streams to run.
    faults : LinkFaults, optional
        Default :meth:`LinkFaults.harsh`.
    seed : int, default 0
        Seeds the streams.
    requests_per_stream : int, default 16
        Requests per stream.
    timeout : float, default 0.02
        The host's reply timeout in s.
    progress : callable, optional
        ``progress(done)`` called every 100 streams.

    Returns
    -------
    FuzzReport
    """
    import warnings

    from poise.hardware.device import _default_gains
    from poise.hardware.link import DisarmUnconfirmedWarning, SerialDevice
    from poise.hardware.pty_server import PtyFirmwareServer

    faults = LinkFaults.harsh() if faults is None else faults
    rng = np.random.default_rng(seed)
    rep = FuzzReport()
    K, u_max = _default_gains()
    with PtyFirmwareServer() as srv, warnings.catch_warnings():
        warnings.simplefilter("ignore", DisarmUnconfirmedWarning)  # a garbled DISARM on close
        for i in range(int(n_streams)):
            srv.mangle = srv.garble = None
            srv.model = FirmwareModel(K, float(u_max))
            truth = _TruthSpy(srv.model)
            link = FaultyLink(faults, seed + 1 + i)
            with SerialDevice(srv.path, timeout=timeout, reset_delay=0.0) as dev:
                srv.mangle, srv.garble = link.to_host, link.to_device
                for _ in range(requests_per_stream):
                    _one_request(dev, truth, rng, rep)
                srv.mangle = srv.garble = None
                rep._end_stream(link, dev)
            if progress is not None and (i + 1) % 100 == 0:
                progress(i + 1)  # type: ignore[operator]
    return rep
