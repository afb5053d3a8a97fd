"""Render speed: ms/frame (median after warm-up) for icospheres at 300^2 and 1024^2, plus PNG encoding.

    python benchmarks/bench_render.py [--repeat 30] [--shading phong] [--ssaa 1] [--wireframe]
    python -m tifluid_bench.bench_render ...      # the same, from an install

`tifluid bench` keeps one of these figures (1280 triangles at 300x300); this adds 81920 triangles,
1024x1024 frames, the shadings and the PNG encoder.
"""
import argparse
import os
import statistics
import time

import numpy as np
import trimesh

from tifluid.kernels.runtime import init, threads
from tifluid.io.frames import encode_png
from tifluid.render.raster import Renderer


def median_ms(fn, repeat, warmup=3):
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--shading", default="phong")
    ap.add_argument("--ssaa", type=int, default=1)
    ap.add_argument("--wireframe", action="store_true")
    args = ap.parse_args()
    init("cpu")

    print(f"arch=cpu threads={threads()} shading={args.shading} ssaa={args.ssaa} wireframe={args.wireframe} "
          f"load={os.getloadavg()[0]:.2f}")
    print(f"{'triangles':>10} {'size':>10} {'ms/frame':>9}")
    image = None
    for subdiv in (3, 6):
        mesh = trimesh.creation.icosphere(subdivisions=subdiv)
        # A droplet-like deformation, so the mesh is not the exact sphere.
        v = mesh.vertices * np.array([1.0, 1.0, 1.3])
        f = mesh.faces
        for size in (300, 1024):
            with Renderer(size, size, ssaa=args.ssaa, max_triangles=len(f)) as r:
                ms = median_ms(lambda: r.render(v, f, shading=args.shading, wireframe=args.wireframe),
                               args.repeat)
                if size == 300:
                    image = r.render(v, f, shading=args.shading, wireframe=args.wireframe)
            print(f"{len(f):>10} {f'{size}x{size}':>10} {ms:>9.2f}")
    ms = median_ms(lambda: encode_png(image), args.repeat)
    print(f"{'PNG encode':>10} {'300x300':>10} {ms:>9.2f}   ({len(encode_png(image)) // 1024} KiB, compress_level=1)")


if __name__ == "__main__":
    main()
