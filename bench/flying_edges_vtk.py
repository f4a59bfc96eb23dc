#!/usr/bin/python3
"""VTK's vtkFlyingEdges3D on the volume bench_marching_cubes writes, for comparison.

    bench_marching_cubes --write-volume /tmp/colon.raw
    /usr/bin/python3 bench/flying_edges_vtk.py /tmp/colon.raw --threads 1 --repeat 5

Reads the raw float32 volume (x fastest, little-endian) and its JSON sidecar
(PATH.json: dims, spacing, origin, iso), runs vtkFlyingEdges3D with normals on (no
scalars, no gradients: the same outputs as colonray's marching cubes) on the given number
of threads (vtkSMPTools), and prints the time of every repetition, the best and the
median, and the triangle and point counts. Uses Debian's python3-vtk9; needs no numpy.
Run it under the same GLIBC_TUNABLES setting as the C++ benchmark.
"""

import argparse
import json
import statistics
import sys
import time

from vtkmodules.vtkCommonCore import vtkSMPTools
from vtkmodules.vtkFiltersCore import vtkFlyingEdges3D
from vtkmodules.vtkIOImage import vtkImageReader2


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("volume", help="raw float32 volume written by bench_marching_cubes --write-volume")
    parser.add_argument("--threads", type=int, default=1, help="vtkSMPTools threads (default 1)")
    parser.add_argument("--repeat", type=int, default=5, help="timed repetitions (default 5)")
    parser.add_argument("--iso", type=float, default=None, help="iso-value in HU (default: the sidecar's)")
    args = parser.parse_args()

    with open(args.volume + ".json", encoding="utf-8") as f:
        meta = json.load(f)
    nx, ny, nz = meta["dims"]
    iso = args.iso if args.iso is not None else meta["iso"]

    reader = vtkImageReader2()
    reader.SetFileName(args.volume)
    reader.SetDataScalarTypeToFloat()
    reader.SetDataByteOrderToLittleEndian()
    reader.SetFileDimensionality(3)
    reader.SetNumberOfScalarComponents(1)
    reader.SetDataExtent(0, nx - 1, 0, ny - 1, 0, nz - 1)
    reader.SetDataSpacing(*meta["spacing"])
    reader.SetDataOrigin(*meta["origin"])
    reader.Update()
    image = reader.GetOutput()
    if image.GetNumberOfPoints() != nx * ny * nz:
        print(f"{args.volume}: read {image.GetNumberOfPoints()} samples, expected {nx * ny * nz}", file=sys.stderr)
        return 1

    vtkSMPTools.Initialize(args.threads)
    contour = vtkFlyingEdges3D()
    contour.SetInputData(image)
    contour.SetValue(0, iso)
    contour.ComputeNormalsOn()
    contour.ComputeGradientsOff()
    contour.ComputeScalarsOff()
    contour.InterpolateAttributesOff()

    times = []
    for _ in range(args.repeat):
        contour.Modified()
        start = time.perf_counter()
        contour.Update()
        times.append(time.perf_counter() - start)
    out = contour.GetOutput()
    print(f"vtkFlyingEdges3D (VTK {vtkSMPTools.GetBackend()} backend, "
          f"{vtkSMPTools.GetEstimatedNumberOfThreads()} threads) on {nx} x {ny} x {nz} at iso {iso:g}")
    print("times ms: " + " ".join(f"{1000 * t:.0f}" for t in times))
    print(f"best {1000 * min(times):.0f} ms, median {1000 * statistics.median(times):.0f} ms, "
          f"{nx * ny * nz / min(times) / 1e6:.0f} M voxels/s")
    print(f"triangles {out.GetNumberOfPolys()}, points {out.GetNumberOfPoints()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
