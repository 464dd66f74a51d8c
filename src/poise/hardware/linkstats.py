"""The link's counters and a latency histogram: what a host knows about its serial link.

:class:`LinkStats` counts what :class:`~poise.hardware.Device` saw: frames sent and received,
corrupt frames (CRC or length), stale replies (a tag that no request in flight carries, e.g.
a reply that arrived after its timeout), out-of-order replies, replies lost (timeouts),
unsolicited frames, ERROR frames and the noise bytes skipped between frames.
:class:`LatencyHistogram` keeps a log-spaced histogram of durations (request round trips, or a
host loop's lateness) in constant memory, with percentiles.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

__all__ = ["LinkStats", "LatencyHistogram", "format_link_report"]


@dataclass
class LinkStats:
    """Counters of a device link (all start at 0).

    Attributes
    ----------
    sent : int
        Frames sent by the host.
    received : int
        Well-formed frames received (CRC valid), whatever they answered.
    matched : int
        Replies matched to the request they answer (by tag).
    corrupt : int
        Frames received with a bad CRC or length (dropped).
    stale : int
        Replies whose tag belongs to no request in flight (late replies to requests that timed
        out, or replies to noise): dropped.
    out_of_order : int
        Replies to a later request of a pipelined batch arriving before an earlier one's (the
        earlier reply was lost).
    timeouts : int
        Requests whose reply never came (their outcome is unknown).
    unsolicited : int
        Frames with tag 0: device-side reports not tied to a request (e.g. the device's own
        ERROR BAD_CRC for bytes it could not parse).
    device_errors : int
        ERROR replies matched to a request (the device refused it).
    noise_bytes : int
        Bytes skipped outside any frame.
    """

    sent: int = 0
    received: int = 0
    matched: int = 0
    corrupt: int = 0
    stale: int = 0
    out_of_order: int = 0
    timeouts: int = 0
    unsolicited: int = 0
    device_errors: int = 0
    noise_bytes: int = 0

    def as_dict(self) -> dict[str, int]:
        """The counters by name."""
        return asdict(self)

    def reset(self) -> None:
        """All counters back to 0."""
        for f in fields(self):
            setattr(self, f.name, 0)

    @property
    def faults(self) -> int:
        """Corrupt, stale, out-of-order, lost and unsolicited frames together."""
        return self.corrupt + self.stale + self.out_of_order + self.timeouts + self.unsolicited


class LatencyHistogram:
    """Durations in log-spaced bins from ``lo`` to ``hi`` seconds (constant memory).

    Parameters
    ----------
    lo, hi : float, default 1e-6, 10.0
        Range of the bins in s; values below ``lo`` (≤ 0 included) fall in the first bin,
        above ``hi`` in the last.
    bins_per_decade : int, default 20
        Resolution: each bin spans a factor ``10**(1/bins_per_decade)`` (12 % at 20).
    """

    def __init__(self, lo: float = 1e-6, hi: float = 10.0, bins_per_decade: int = 20) -> None:
        if not (0 < lo < hi and math.isfinite(hi)) or bins_per_decade < 1:
            raise ValueError(
                f"need 0 < lo < hi (finite) and bins_per_decade >= 1; got {lo}, {hi}, "
                f"{bins_per_decade}"
            )
        self.lo, self.hi = float(lo), float(hi)
        self.bins_per_decade = int(bins_per_decade)
        n = int(math.ceil(math.log10(hi / lo) * bins_per_decade))
        #: Bin edges in s, shape (n + 1,).
        self.edges = lo * 10.0 ** (np.arange(n + 1) / bins_per_decade)
        #: Counts per bin, shape (n,).
        self.counts = np.zeros(n, dtype=np.int64)
        self.count = 0
        self.total = 0.0
        self.max = 0.0
        self.min = math.inf

    def add(self, seconds: float) -> None:
        """Count one duration.

        Parameters
        ----------
        seconds : float
            The duration in s (≤ ``lo`` counts in the first bin; NaN is ignored).
        """
        v = float(seconds)
        if math.isnan(v):
            return
        if v <= self.lo:
            i = 0
        else:
            i = min(int(math.log10(v / self.lo) * self.bins_per_decade), len(self.counts) - 1)
        self.counts[i] += 1
        self.count += 1
        self.total += v
        self.max = max(self.max, v)
        self.min = min(self.min, v)

    def percentile(self, q: float) -> float:
        """A percentile in s, to the bin's resolution (NaN when empty).

        The value is the geometric centre of the bin holding it, clipped to the observed
        minimum and maximum.

        Parameters
        ----------
        q : float
            Percentile, 0 … 100.
        """
        if not 0 <= q <= 100:
            raise ValueError(f"q must be in [0, 100]; got {q}")
        if self.count == 0:
            return math.nan
        rank = q / 100.0 * self.count
        i = int(np.searchsorted(np.cumsum(self.counts), max(rank, 1e-12)))
        i = min(i, len(self.counts) - 1)
        mid = math.sqrt(self.edges[i] * self.edges[i + 1])
        return min(max(mid, self.min), self.max)

    @property
    def mean(self) -> float:
        """Mean duration in s (NaN when empty)."""
        return self.total / self.count if self.count else math.nan

    def reset(self) -> None:
        """Empty the histogram."""
        self.counts[:] = 0
        self.count, self.total, self.max, self.min = 0, 0.0, 0.0, math.inf

    def as_dict(self) -> dict[str, object]:
        """Count, mean, min, max, p50/p90/p99 in s, and the non-empty bins (lower edge → count)."""
        nz = np.flatnonzero(self.counts)
        return {
            "count": self.count,
            "mean_s": self.mean,
            "min_s": self.min if self.count else math.nan,
            "max_s": self.max if self.count else math.nan,
            "p50_s": self.percentile(50),
            "p90_s": self.percentile(90),
            "p99_s": self.percentile(99),
            "bins": [[float(self.edges[i]), int(self.counts[i])] for i in nz],
        }


def format_link_report(
    stats: dict[str, int],
    round_trip: LatencyHistogram,
    lateness: LatencyHistogram | None = None,
    period: float | None = None,
) -> str:
    """The link's counters and the two latency histograms, as text lines.

    Parameters
    ----------
    stats : dict
        :meth:`poise.hardware.LinkStats.as_dict`.
    round_trip : LatencyHistogram
        Request round trips (s).
    lateness : LatencyHistogram, optional
        A host loop's lateness against its schedule (s).
    period : float, optional
        The loop's period in s.

    Returns
    -------
    str
        ``link: ...`` counters, then per histogram a percentile line and its bins as bars.
    """
    counters = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in stats.items())
    lines = [f"link: {counters}"]
    per = f"period {period * 1e3:.3g} ms, " if period else ""
    for name, h in (("round trip", round_trip), ("loop lateness", lateness)):
        if h is not None and h.count:
            lines.append(
                f"{name}: p50 {h.percentile(50) * 1e3:.3g} ms, p90 {h.percentile(90) * 1e3:.3g}"
                f" ms, p99 {h.percentile(99) * 1e3:.3g} ms, max {h.max * 1e3:.3g} ms "
                f"({per}{h.count} samples)"
            )
            lines += _text_histogram(h)
    return "\n".join(lines)


def _text_histogram(h: LatencyHistogram, width: int = 40) -> list[str]:
    d = h.as_dict()["bins"]
    peak = max(c for _, c in d)
    return [f"  {lo * 1e3:9.3g} ms {'#' * max(1, round(width * c / peak)):<{width}} {c}"
            for lo, c in d]  # fmt: skip
