"""Issue 11's first fuzzing find: requests and replies slipped apart for good after one fault.

Before protocol version 2, five noise bytes ``A5 81 00 00 00`` ahead of a reply, or one reply
arriving after its timeout, made :class:`SerialDevice` pair every later request with the
previous reply (``arm()`` returned armed=False while the board was armed). Now replies are
matched by tag: these tests check every state reported against the device's truth.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from poise.hardware import (
    DeviceError,
    DeviceTimeout,
    Frame,
    FrameDecoder,
    LatencyHistogram,
    LinkStats,
    PtyFirmwareServer,
    SensorSample,
    VirtualDevice,
)
from poise.hardware.base import Device
from poise.hardware.faults import (
    FRAME_LIKE_NOISE,
    FaultyDevice,
    FaultyLink,
    LinkFaults,
    fuzz_link,
)

G = 9.81
LEVEL = SensorSample(0.0, 0.0, G, 0.0, G, 0.0)


class Truth:
    """Wraps a pty server's model: the last reply it sent for each tag."""

    def __init__(self, srv: PtyFirmwareServer) -> None:
        self.sent: dict[int, Frame] = {}
        self._dec = FrameDecoder()
        self._feed = srv.model.feed
        srv.model.feed = self.feed  # type: ignore[method-assign]

    def feed(self, data: bytes) -> bytes:
        out = self._feed(data)
        for ev in self._dec.feed(out):
            if isinstance(ev, Frame):
                self.sent[ev.tag] = ev
        return out


def _serial(srv: PtyFirmwareServer, timeout: float = 0.1):
    pytest.importorskip("serial")
    from poise.hardware import SerialDevice

    return SerialDevice(srv.path, timeout=timeout, reset_delay=0.0)


def _check_state(dev, truth: Truth, srv: PtyFirmwareServer, st) -> None:
    """The state returned is what the firmware sent for this request; armed agrees."""
    assert truth.sent[dev._tag].payload == st.payload()
    assert dev.armed == srv.model.armed == st.armed


@pytest.mark.parametrize("where", ["before the reply", "before the request"])
def test_frame_like_noise_does_not_shift_later_replies(where: str) -> None:
    pytest.importorskip("pty")
    with PtyFirmwareServer() as srv:
        truth = Truth(srv)
        with _serial(srv, timeout=0.5) as dev:  # a loaded machine: no spurious timeouts
            dev.sensor(LEVEL)
            for want_armed in (True, False, True, False, True, False):
                if where == "before the reply":
                    srv.inject(FRAME_LIKE_NOISE)
                else:  # the board receives it first: it swallows the request's start byte
                    srv.garble = lambda d: (setattr(srv, "garble", None), FRAME_LIKE_NOISE + d)[1]
                for _attempt in range(3):
                    try:
                        st = dev.arm() if want_armed else dev.disarm()
                        break
                    except DeviceTimeout as exc:  # the request (or reply) was destroyed
                        assert "state is unknown" in str(exc) and dev.armed is None
                else:
                    raise AssertionError("three requests in a row lost")
                assert st.armed is want_armed
                _check_state(dev, truth, srv, st)
            assert dev.stats.corrupt + dev.stats.unsolicited >= 1


def test_late_replies_are_dropped_as_stale_not_taken_for_the_next() -> None:
    pytest.importorskip("pty")
    with PtyFirmwareServer() as srv:
        truth = Truth(srv)
        link = FaultyLink(LinkFaults(delay_rx=0.04), seed=7)
        with _serial(srv, timeout=0.05) as dev:
            dev.sensor(LEVEL)
            srv.mangle = link.to_host
            rng = np.random.default_rng(1)
            confirmed = unknown = 0
            for _ in range(150):
                want = bool(rng.random() < 0.5)
                try:
                    st = dev.arm() if want else dev.disarm()
                except DeviceTimeout:
                    unknown += 1
                    assert dev.armed is None
                    continue
                confirmed += 1
                assert st.armed is want  # before the fix: the previous request's answer
                _check_state(dev, truth, srv, st)
            assert link.applied.get("delay_rx", 0) >= 2 and unknown >= 2
            assert dev.stats.stale >= 2 and confirmed == 150 - unknown


def test_fuzzed_streams_report_no_wrong_state() -> None:
    rep = fuzz_link(1500, LinkFaults.harsh(), seed=11)
    assert rep.wrong == 0, rep.examples
    # the faults really happened, and each kind of counter moved
    assert set(rep.faults) == {
        "noise_tx", "noise_rx", "flip_tx", "flip_rx", "drop_rx", "truncate_rx", "delay_rx",
        "duplicate_rx",
    }  # fmt: skip
    for name in ("corrupt", "stale", "timeouts", "unsolicited", "out_of_order", "noise_bytes"):
        assert rep.stats[name] > 0, name
    assert rep.unknown > 0 and rep.confirmed > 0.6 * rep.requests


def test_the_fuzzer_catches_a_host_that_pairs_replies_by_order(monkeypatch) -> None:
    """The oracle can fail: with tags ignored (the old host), wrong states are reported."""

    def by_order(self, tags, deadline):  # noqa: ANN001
        while True:
            ev = self.read_event()
            if isinstance(ev, Frame):
                return ev

    monkeypatch.setattr(Device, "_await", by_order)
    rep = fuzz_link(200, LinkFaults(delay_rx=0.04, noise_rx=0.04), seed=2)
    assert rep.wrong > 10


def test_faulty_device_without_faults_is_the_virtual_device() -> None:
    rng = np.random.default_rng(0)
    samples = [SensorSample(*v) for v in rng.normal(0, 1, (50, 6))]
    with FaultyDevice(LinkFaults()) as a, VirtualDevice() as b:
        assert a.run(samples) == b.run(samples)
        assert a.stats.faults == 0 and a.stats.matched == 50 == a.stats.sent


def test_a_batch_with_a_lost_reply_says_which_and_keeps_the_rest_apart() -> None:
    dev = FaultyDevice(LinkFaults())
    orig = dev.link.to_host

    def drop_third(data: bytes) -> bytes:  # the third reply of the batch: the fourth comes first
        frames = [e for e in FrameDecoder().feed(data) if isinstance(e, Frame)]
        return b"".join(f.encode() for i, f in enumerate(frames) if i != 2)

    dev.link.to_host = drop_third  # type: ignore[method-assign]
    with pytest.raises(DeviceError, match="reply to SENSOR sample 2 .* was lost"):
        dev.run([LEVEL] * 5)
    assert dev.armed is None and dev.stats.out_of_order == 1
    dev.link.to_host = orig  # type: ignore[method-assign]
    st = dev.get_state()  # the batch's leftover replies are stale, not this one's
    assert st.seq == 5 and dev.armed is False and dev.stats.stale == 2


def test_link_faults_validate() -> None:
    with pytest.raises(ValueError, match="delay_rx must be a probability"):
        LinkFaults(delay_rx=1.5)
    with pytest.raises(ValueError, match="burst"):
        LinkFaults(burst=0)


def test_latency_histogram_percentiles_match_numpy(rng: np.random.Generator) -> None:
    x = rng.lognormal(math.log(2e-3), 0.5, 5000)
    h = LatencyHistogram()
    for v in x:
        h.add(v)
    h.add(float("nan"))  # ignored
    assert h.count == 5000 and h.max == x.max() and h.min == x.min()
    for q in (10, 50, 90, 99):
        assert h.percentile(q) == pytest.approx(np.percentile(x, q), rel=0.13)
    d = h.as_dict()
    assert sum(c for _, c in d["bins"]) == 5000 and d["mean_s"] == pytest.approx(x.mean())
    assert math.isnan(LatencyHistogram().percentile(50))
    with pytest.raises(ValueError):
        h.percentile(101)


def test_link_stats_count_and_reset() -> None:
    s = LinkStats(corrupt=2, stale=1, timeouts=3)
    assert s.faults == 6 and s.as_dict()["stale"] == 1
    s.reset()
    assert s.faults == 0 and s.as_dict() == LinkStats().as_dict()
