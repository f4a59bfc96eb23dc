#!/usr/bin/python3
"""100 renders of a 256 x 256 frame from one colonray.Session against 100 command-line runs.

The same scene both ways: the built-in default scene at 256 x 256 pixels. Each
`colonray render` builds the phantom, the mesh and the BVH again before it traces; the
Session builds them once and every later render only traces and shades. Wall time,
CPU time (the process for the Session, the children for the command line) and the load
average are printed as a Markdown table row for bench/README.md.

    PYTHONPATH=build/python /usr/bin/python3 bench/python_session_vs_cli.py \
        --colonray build/src/app/colonray [--renders 100] [--cli-runs 100]
"""

import argparse
import os
import resource
import subprocess
import tempfile
import time

import colonray

SETS = ["camera.width=256", "camera.height=256"]


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--colonray", default="build/src/app/colonray", help="the command line to compare with")
    parser.add_argument("--renders", type=int, default=100, help="renders from the Session")
    parser.add_argument("--cli-runs", type=int, default=100, help="command-line invocations")
    parser.add_argument("--cli-budget", type=float, default=0.0,
                        help="stop the command-line runs after this many seconds (0: none) and scale the "
                             "measured mean to --renders frames; the table says how many ran")
    args = parser.parse_args()

    load_before = os.getloadavg()
    # --- the Session: construction and every render, the stage builds included ---
    cpu0, t0 = time.process_time(), time.perf_counter()
    scene = colonray.Scene.default()
    for s in SETS:
        scene.set(s)
    session = colonray.Session(scene)
    first = None
    for i in range(args.renders):
        frame = session.render(aovs=[])
        if i == 0:
            first = time.perf_counter() - t0
    session_wall, session_cpu = time.perf_counter() - t0, time.process_time() - cpu0
    load_mid = os.getloadavg()
    print(f"session: {args.renders} renders {session_wall:.2f} s wall, {session_cpu:.2f} s CPU "
          f"(first {first:.2f} s)", flush=True)

    # --- the command line: every run from scratch, writing its PNG ---
    with tempfile.TemporaryDirectory() as tmp:
        command = [args.colonray, "-q", "render", "-o", os.path.join(tmp, "f.png")]
        for s in SETS:
            command += ["--set", s]
        cpu1, t1 = children_cpu(), time.perf_counter()
        runs = 0
        while runs < args.cli_runs:
            subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
            runs += 1
            elapsed = time.perf_counter() - t1
            print(f"  command line: {runs} runs, {elapsed:.1f} s", flush=True)
            if args.cli_budget and elapsed > args.cli_budget:
                break
        args.cli_runs = runs
        cli_wall, cli_cpu = time.perf_counter() - t1, children_cpu() - cpu1
    load_after = os.getloadavg()

    per_render = (session_wall - first) / max(args.renders - 1, 1)
    cli_total_100 = cli_wall / args.cli_runs * args.renders  # the same number of frames
    cli_cpu_100 = cli_cpu / args.cli_runs * args.renders
    print(f"frame {frame['image'].shape[1]} x {frame['image'].shape[0]}", flush=True)
    print(f"session: first render with the stage builds {first:.2f} s, then {1000 * per_render:.1f} ms a render")
    print(f"command line: {args.cli_runs} runs {cli_wall:.2f} s wall, {cli_cpu:.2f} s CPU "
          f"({cli_wall / args.cli_runs:.2f} s a run)")
    print(f"speed-up for {args.renders} frames: {cli_total_100 / session_wall:.1f}x wall, "
          f"{cli_cpu_100 / session_cpu:.1f}x CPU")
    loads = " / ".join(f"{a[0]:.1f}" for a in (load_before, load_mid, load_after))
    print(f"load average (1 min) before / between / after: {loads}")
    print()
    print("| | frames | wall s | CPU s | per frame (wall) |")
    print("|---|---|---|---|---|")
    print(f"| one `Session`, {args.renders} × `render()` | {args.renders} | {session_wall:.1f} | {session_cpu:.1f} | "
          f"{1000 * session_wall / args.renders:.0f} ms (first {first:.2f} s, then {1000 * per_render:.0f} ms) |")
    print(f"| {args.cli_runs} × `colonray render` | {args.cli_runs} | {cli_wall:.1f} | {cli_cpu:.1f} | "
          f"{cli_wall / args.cli_runs:.2f} s |")
    print(f"| **ratio (command line / Session, {args.renders} frames)** | | **{cli_total_100 / session_wall:.1f}×** | "
          f"**{cli_cpu_100 / session_cpu:.1f}×** | |")


if __name__ == "__main__":
    main()
