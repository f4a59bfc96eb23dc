#!/usr/bin/env python3
"""Viewer figures (bench/README.md#viewer): input to first frame on the page and the
first-frame rate at 512² for the plain model, and the time to 64 AO samples while
still, in headless chromium against `colonray view` (the browser test's driver).

usage: /usr/bin/python3 bench/bench_viewer.py --colonray build/src/app/colonray [--scene scenes/default.toml]
Prints wall time (measured by the page: input event to the frame drawn), the server's
CPU time for the same span (/proc/PID/stat) and the load average (a shared machine).
"""
import argparse
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "browser"))
from cdp import Browser  # noqa: E402
from viewer_process import Viewer  # noqa: E402


def cpu_seconds(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def loadavg():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def set_control(b, key, value):
    b.evaluate(f"(() => {{ const s = document.getElementById('ctl-{key}'); s.value = '{value}';"
               " s.dispatchEvent(new Event('change')); })()")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--colonray", required=True)
    ap.add_argument("--scene", default=os.path.join(os.path.dirname(__file__), "..", "scenes", "default.toml"))
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--ao-runs", type=int, default=3)
    args = ap.parse_args()
    work = tempfile.mkdtemp(prefix="colonray-bench-viewer-")
    t0 = time.time()
    viewer = Viewer(args.colonray, os.path.abspath(args.scene), os.path.join(work, "bookmarks"))
    print(f"colonray view ready (stages built) in {time.time() - t0:.1f} s; load average {loadavg()}")
    b = Browser(os.path.join(work, "profile"))
    try:
        b.call("Page.navigate", url=viewer.url)
        b.wait_for("window.colonray && window.colonray.refined", 300, "the first frame")
        size = b.evaluate("[document.querySelector('canvas').width, document.querySelector('canvas').height]")
        # Plain model: one level a view. Each input waits for its frame (sequential).
        lat, render, cpu = [], [], []
        for i in range(args.frames):
            n = b.evaluate("window.colonray.stats.frames")
            c0 = cpu_seconds(viewer.proc.pid)
            b.key("a" if i % 2 else "d", "KeyA" if i % 2 else "KeyD", 65 if i % 2 else 68)
            b.wait_for(f"window.colonray.stats.frames > {n} && window.colonray.refined", 60, "a frame")
            cpu.append(cpu_seconds(viewer.proc.pid) - c0)
            lat.append(b.evaluate("window.colonray.stats.firstFrameMs.at(-1)"))
            render.append(b.evaluate("window.colonray.last.header.render_ms"))
        med = statistics.median(lat)
        print(f"plain model ({size[0]} x {size[1]}), {args.frames} inputs, load average {loadavg()}:")
        print(f"  input -> first frame on the page: median {med:.1f} ms, p90 {sorted(lat)[int(0.9 * len(lat))]:.1f} ms,"
              f" min {min(lat):.1f} ms")
        print(f"  first-frame rate (1 / median latency): {1000 / med:.1f} frames/s;"
              f" server render median {statistics.median(render):.1f} ms;"
              f" server CPU per frame median {1000 * statistics.median(cpu):.0f} ms")
        # AO: 64 samples, while still.
        set_control(b, "ao.samples", "64")
        b.wait_for("window.colonray.refined && window.colonray.last.header.samples === 64", 300, "64 AO samples")
        times, cpus, firsts = [], [], []
        for i in range(args.ao_runs):
            b.evaluate("window.colonray.stats.finalMs = []; window.colonray.stats.firstFrameMs = []")
            c0 = cpu_seconds(viewer.proc.pid)
            b.key("a" if i % 2 else "d", "KeyA" if i % 2 else "KeyD", 65 if i % 2 else 68)
            b.wait_for("window.colonray.stats.finalMs.length > 0", 300, "the 64-sample frame")
            cpus.append(cpu_seconds(viewer.proc.pid) - c0)
            times.append(b.evaluate("window.colonray.stats.finalMs[0]"))
            firsts.append(b.evaluate("window.colonray.stats.firstFrameMs[0]"))
        print(f"AO 64 samples (levels 1, 4, 16, 64), {args.ao_runs} runs, load average {loadavg()}:")
        print(f"  input -> first frame (1 sample): median {statistics.median(firsts):.0f} ms")
        print(f"  input -> 64-sample frame: median {statistics.median(times):.0f} ms wall,"
              f" {1000 * statistics.median(cpus):.0f} ms server CPU")
    finally:
        b.close()
        viewer.stop()


if __name__ == "__main__":
    sys.exit(main())
