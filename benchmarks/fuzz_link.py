"""Fuzz the host link: random request streams through a faulty line, wrong states counted.

Issue 11's target: ≥ 10⁵ fuzzed streams through the host link with 0 wrong states reported.
Two paths, each stream a fresh device and 16 random requests (SENSOR samples and pipelined
batches, ARM, DISARM, GET_STATE, SET_MODE, GET_PARAMS) under :meth:`LinkFaults.harsh` (noise
bursts both ways — a third of them the frame-like ``A5 81 00 00 00`` —, bit flips, lost,
truncated, late and duplicated replies):

- ``in-process``: :class:`poise.hardware.faults.FaultyDevice`, the firmware's model behind
  the faulty line; a missing reply is an instant timeout, so 10⁵ streams take minutes.
- ``serial``: :class:`poise.hardware.SerialDevice` on a pty served by the same model, with
  real timeouts (the serial host's reading, flushing and start-up probe in the loop).

Every reply a host confirms is compared with what the model sent for that request's tag, and
``Device.armed`` with the model's flag. The peer figure is the old host behaviour (replies
paired by order) on the same faults, measured in the same run: it must report wrong states.

Run: ``python benchmarks/fuzz_link.py [--streams 100000] [--serial 500] [--seed 0]``.
"""

from __future__ import annotations

import argparse
import sys
import time

from poise.hardware.base import Device
from poise.hardware.faults import LinkFaults, fuzz_link, fuzz_serial


def _report(name: str, rep, seconds: float) -> None:  # noqa: ANN001
    share = rep.confirmed / max(rep.requests, 1)
    print(
        f"{name:<22} {rep.streams:>7} streams {rep.requests:>8} requests "
        f"({rep.frames} frames) in {seconds:6.1f} s: confirmed {share:6.1%}, "
        f"unknown {rep.unknown}, refused {rep.refused}, WRONG {rep.wrong}"
    )
    print(f"{'':<22} faults applied: {dict(sorted(rep.faults.items()))}")
    print(f"{'':<22} host counters: {rep.stats}")
    for ex in rep.examples[:3]:
        print(f"{'':<22} e.g. {ex}")


def _by_order(self, tags, deadline):  # noqa: ANN001
    """The host before protocol v2: the next frame is the reply."""
    from poise.hardware.protocol import Frame

    while True:
        ev = self.read_event()
        if isinstance(ev, Frame):
            return ev


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--streams", type=int, default=100_000, help="in-process streams")
    ap.add_argument("--serial", type=int, default=500, help="streams through a pty")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    faults = LinkFaults.harsh()
    print(f"faults: {faults}")
    wrong = total = 0

    t = time.perf_counter()
    rep = fuzz_link(
        a.streams, faults, seed=a.seed,
        progress=lambda n: print(f"  ... {n} streams", file=sys.stderr, flush=True)
        if n % 10_000 == 0 else None,
    )  # fmt: skip
    _report("in-process (tags)", rep, time.perf_counter() - t)
    wrong, total = wrong + rep.wrong, total + rep.requests

    if a.serial:
        t = time.perf_counter()
        rep = fuzz_serial(
            a.serial, faults, seed=a.seed + 10**7,
            progress=lambda n: print(f"  ... {n} serial streams", file=sys.stderr, flush=True),
        )  # fmt: skip
        _report("serial pty (tags)", rep, time.perf_counter() - t)
        wrong, total = wrong + rep.wrong, total + rep.requests

    peer_n = max(1000, a.streams // 100)
    saved = Device._await
    Device._await = _by_order  # type: ignore[method-assign]
    try:
        t = time.perf_counter()
        old = fuzz_link(peer_n, faults, seed=a.seed)
    finally:
        Device._await = saved  # type: ignore[method-assign]
    _report("peer: paired by order", old, time.perf_counter() - t)
    print(
        f"wrong states per 1000 requests: tags {1000 * wrong / max(total, 1):.3g}, "
        f"paired by order {1000 * old.wrong / max(old.requests, 1):.3g}"
    )
    return 1 if wrong else 0


if __name__ == "__main__":
    raise SystemExit(main())
