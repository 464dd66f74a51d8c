"""A live run of ``poise dashboard`` in headless Chromium: page update rate, loop timing.

Run:  python benchmarks/bench_dashboard.py [--device virtual simavr] [--duration 30]
      [--chromium /usr/bin/chromium] [--json FILE]

For each device, ``poise dashboard DEVICE --port 0 --no-browser`` runs as its own process (as
a user runs it); Chromium (driven by playwright, another process) opens the printed URL, arms
the device through the page's confirmation dialog and releases the twin's body, and the page
then receives telemetry for ``--duration`` seconds. Printed, per device:

* the page's update rate (data messages received per second, counted by the page itself) and
  the telemetry rows per second it received, against the targets: 20 messages/s (the issue's
  ≥ 20 Hz) and the sensor rate, 100 rows/s;
* the loop's tick rate and its lateness (how late each tick starts against its deadline:
  p50/p90/p99/max) against the sensor period (10 ms), the late ticks (> one period), the
  resyncs (stalls > 0.25 s), and the SENSOR request's round trip; from ``/api/status`` at the
  end of the run (the histogram covers the whole run, page load included);
* whether the device was still armed and balancing at the end, and that Ctrl-C stopped the
  dashboard with the device disarmed.

``simavr`` needs the AVR toolchain (``make -C firmware``); it is skipped, saying why, without.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
TARGET_HZ = 20.0


def start_dashboard(device: str) -> tuple[subprocess.Popen[str], str]:
    cmd = [sys.executable, "-m", "poise", "dashboard", device, "--port", "0", "--no-browser"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    t_end = time.monotonic() + 120
    while time.monotonic() < t_end:
        line = proc.stdout.readline()
        if not line:
            break
        if "http://" in line:
            return proc, line[line.index("http://") :].strip()
    proc.kill()
    raise RuntimeError(f"poise dashboard {device} did not print its URL: {proc.stderr.read()}")


def status(url: str) -> dict:
    base, token = url.split("/?token=")
    with urllib.request.urlopen(f"{base}/api/status?token={token}", timeout=10) as r:
        return json.load(r)


def window_percentiles(before: dict, after: dict, period: float) -> dict:
    """Percentiles of the ticks between two status reads: the histograms' bin difference.

    A bin's value is its geometric centre (bins_per_decade = 20 of LatencyHistogram: 12 %)."""
    counts: dict[float, int] = {e: c for e, c in after["bins"]}
    for e, c in before["bins"]:
        counts[e] = counts.get(e, 0) - c
    edges = sorted(e for e, c in counts.items() if c > 0)
    total = sum(counts[e] for e in edges)
    out: dict = {"count": total}
    step = 10 ** (1 / 20)
    for q in (50, 90, 99, 99.9):
        rank, acc = q / 100 * total, 0
        for e in edges:
            acc += counts[e]
            if acc >= rank:
                out[f"p{q:g}_s"] = e * step**0.5
                break
    late = sum(c for e, c in counts.items() if c > 0 and e >= period)
    out["late_ticks"] = late
    out["max_bin_s"] = edges[-1] * step if edges else float("nan")
    return out


def run_one(device: str, duration: float, chromium: str) -> dict:
    from playwright.sync_api import sync_playwright

    proc, url = start_dashboard(device)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.goto(url)
            for _ in range(200):
                if page.evaluate("window.poiseDashboard && window.poiseDashboard.frames > 10"):
                    break
                time.sleep(0.05)
            page.click("#reset-device")
            time.sleep(0.5)
            page.click("#arm")
            page.click("#arm-confirm")
            time.sleep(0.3)
            page.click("#release")
            s0 = status(url)
            f0, r0 = page.evaluate("[window.poiseDashboard.frames, window.poiseDashboard.rows]")
            t0 = time.monotonic()
            time.sleep(duration)
            f1, r1 = page.evaluate("[window.poiseDashboard.frames, window.poiseDashboard.rows]")
            t1 = time.monotonic()
            s1 = status(url)
            browser.close()
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
    dt = t1 - t0
    return {
        "device": device,
        "duration_s": dt,
        "page_msgs_per_s": (f1 - f0) / dt,
        "page_rows_per_s": (r1 - r0) / dt,
        "ticks_per_s": (s1["ticks"] - s0["ticks"]) / dt,
        "sensor_dt_s": s1["sensor_dt"],
        "lateness": s1["lateness"],
        "window": window_percentiles(s0["lateness"], s1["lateness"], s1["sensor_dt"]),
        "late_ticks": s1["overruns"],
        "resyncs": s1["resyncs"],
        "jitter_s": s1["jitter_s"],
        "rtt": s1["rtt"],
        "link": s1["link"],
        "armed_at_end": s1["armed"],
        "events": s1["events"],
        "exit_code": proc.returncode,
        "disarmed_on_exit": "the device is disarmed" in err,
    }


def report(r: dict) -> None:
    period = r["sensor_dt_s"]
    lat, rtt = r["lateness"], r["rtt"]
    ms = lambda v: f"{1e3 * v:7.2f} ms" if v is not None else "      – "  # noqa: E731
    print(f"\n== {r['device']}: {r['duration_s']:.1f} s live, armed, the body released")
    print(f"page update rate   {r['page_msgs_per_s']:6.1f} msg/s   target {TARGET_HZ:g}  "
          f"ratio {r['page_msgs_per_s'] / TARGET_HZ:.2f}")  # fmt: skip
    print(f"rows to the page   {r['page_rows_per_s']:6.1f} rows/s  sensor rate {1 / period:g}  "
          f"ratio {r['page_rows_per_s'] * period:.2f}")  # fmt: skip
    print(f"loop tick rate     {r['ticks_per_s']:6.1f} Hz      target {1 / period:g}  "
          f"ratio {r['ticks_per_s'] * period:.3f}")  # fmt: skip
    print(f"tick lateness      (whole run, {lat['count']} ticks; period {1e3 * period:g} ms)")
    for k in ("p50_s", "p90_s", "p99_s", "max_s"):
        v = lat[k]
        print(f"  {k[:-2]:<4} {ms(v)}   {v / period:6.3f} of the period")
    w = r["window"]
    print(f"tick lateness      (the {r['duration_s']:.0f} s window only, {w['count']} ticks)")
    for k in ("p50_s", "p90_s", "p99_s", "p99.9_s"):
        v = w[k]
        print(f"  {k[:-2]:<5}{ms(v)}   {v / period:6.3f} of the period")
    print(
        f"  late ticks (>= 1 period) {w['late_ticks']} "
        f"({100 * w['late_ticks'] / max(w['count'], 1):.1f} %), worst bin < {ms(w['max_bin_s'])}"
    )
    print(f"late ticks (> 1 period) {r['late_ticks']}, resyncs {r['resyncs']}, "
          f"period jitter (last 100) {ms(r['jitter_s'])}")  # fmt: skip
    print(f"SENSOR round trip  p50 {ms(rtt.get('p50_s'))}  p99 {ms(rtt.get('p99_s'))}  "
          f"max {ms(rtt.get('max_s'))}")  # fmt: skip
    link = r["link"]
    faults = {k: v for k, v in link.items() if k not in ("sent", "received", "matched") and v}
    print(f"link: {link.get('sent')} sent, {link.get('matched')} matched, faults {faults or 0}")
    print(f"armed at the end: {r['armed_at_end']}; Ctrl-C: exit {r['exit_code']}, "
          f"disarmed {'confirmed' if r['disarmed_on_exit'] else 'NOT reported'}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--device", nargs="+", default=["virtual", "simavr"])
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--chromium", default=os.environ.get("POISE_CHROMIUM", "/usr/bin/chromium"))
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    print(f"poise dashboard live run; {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs, Python {platform.python_version()}")  # fmt: skip
    results = []
    for dev in a.device:
        if dev == "simavr":
            from poise.hardware import firmware_dir, toolchain_problem

            problem = toolchain_problem(firmware_dir())
            if problem:
                print(f"\n== simavr: skipped ({problem})")
                continue
        r = run_one(dev, a.duration, a.chromium)
        report(r)
        results.append(r)
    if a.json:
        a.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
