#!/usr/bin/python3
"""Ambient occlusion: error against run time for sample counts and sample sequences.

Sweeps ao.samples x ao.sequence on the default scene (thesis figure 4.2's view) with
ambient occlusion on, measures each row's AO factor against a converged reference
(colonray's experiment code: progressive Sobol' passes until the per-pixel standard error
is below a bound, cached on disk, docs/experiments.md) and plots RMSE against render CPU
time, log-log, one line per sequence. One Session runs everything: the phantom, the mesh
and the BVH are built once for all rows and the reference.

    PYTHONPATH=build/python /usr/bin/python3 examples/ao_experiment.py -o out/ao_experiment.png

Options: --size N renders N x N pixels (default 128; the scene's own 512 costs about 16
times the tracing; a 48-pixel 2 x 2 grid took 41 s wall on a heavily shared 2-core machine,
most of it building the phantom), --samples and --sequences choose the grid,
--reference mesh|implicit the path of the converged reference (default mesh, the
cheaper; the sampling error does not depend on the surface it is sampled on, see
bench/README.md "Experiments").
"""

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no display needed
import matplotlib.pyplot as plt  # noqa: E402

import colonray  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", default="out/ao_experiment.png", help="plot (PNG or PDF)")
    parser.add_argument("--size", type=int, default=128, help="image width and height in pixels")
    parser.add_argument("--samples", default="4,16,64,256", help="ao.samples values, comma-separated")
    parser.add_argument("--sequences", default="random,stratified,sobol", help="ao.sequence values")
    parser.add_argument("--reference", choices=["mesh", "implicit"], default="mesh",
                        help="path of the converged reference (implicit: the exact surface, about 3x the CPU time)")
    parser.add_argument("--no-cache", action="store_true", help="recompute the converged reference")
    args = parser.parse_args()

    scene = colonray.Scene.default()
    scene.set("camera.width", args.size).set("camera.height", args.size)
    # The thesis's "128 rays / 3 voxels" flavour of AO (scenes/ao_128rays_3vox.toml).
    scene.set("ao.enabled", True).set("ao.max_distance", 3.0).set("ao.unit", "voxels")
    session = colonray.Session(scene)

    samples = [int(s) for s in args.samples.split(",")]
    sequences = args.sequences.split(",")
    start = time.perf_counter()
    result = session.compare(sweep={"ao.samples": samples, "ao.sequence": sequences}, reference=args.reference,
                             use_cache=not args.no_cache)
    wall = time.perf_counter() - start
    sweep = result["sweep"]
    reference = sweep["reference"]["renders"][0]

    print(f"{'samples':>8} {'sequence':>10} {'AO RMSE':>10} {'render CPU s':>13}")
    curves = {}
    for row in sweep["rows"]:
        n, seq = int(row["values"]["ao.samples"]), row["values"]["ao.sequence"]
        rmse, cpu = row["errors"]["ao"]["rmse"], row["cpu_s"]
        curves.setdefault(seq, []).append((cpu, rmse, n))
        print(f"{n:8d} {seq:>10} {rmse:10.5f} {cpu:13.3f}")
    print(f"converged reference: {reference['samples_per_pixel']} samples a pixel, "
          f"{'from the disk cache' if reference['from_disk'] else 'computed now'}; whole sweep {wall:.1f} s")
    built = [t for t in session.timings() if t["stage"] in ("volume", "marching cubes", "bvh build")]
    print("stages computed once: " + ", ".join(f"{t['stage']} {t['seconds']:.2f} s" for t in built if t["note"] != "reused"))

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for seq, points in curves.items():
        points.sort()
        ax.plot([p[0] for p in points], [p[1] for p in points], marker="o", label=seq)
        for cpu, rmse, n in points:
            ax.annotate(str(n), (cpu, rmse), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("render CPU time per frame (s, all threads)")
    ax.set_ylabel("AO factor RMSE vs converged reference")
    ax.set_title(f"AO samples x sequence, default scene, {args.size}\u00b2 px")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(title="ao.sequence")
    fig.tight_layout()
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
