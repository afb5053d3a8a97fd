"""Glass (ray-traced) render speed: ms per 300x300 frame, median after warm-up, upload and BVH refit
included, for the paper's mesh, a 1280-triangle icosphere and a 10k-vertex icosphere.

    python benchmarks/bench_glass.py [--quick] [--size 300] [--ssaa 1] [--backdrop checker]

The rows come from `tifluid.glass.bench_rows` / `tifluid.glass.benchmark` (for `tifluid bench`).
"""
import argparse
import os

from tifluid import glass, meshes
from tifluid._ti import init, threads

CASES = [("octasphere(3)", meshes.octasphere, 3), ("icosphere(3)", meshes.icosphere, 3),
         ("icosphere(5)", meshes.icosphere, 5)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--size", type=int, default=300)
    ap.add_argument("--ssaa", type=int, default=1, choices=(1, 2, 4))
    ap.add_argument("--backdrop", default="checker", choices=glass.BACKDROPS[:2])
    ap.add_argument("--arch", default="cpu", choices=("cpu", "gpu"))
    args = ap.parse_args()
    arch = init(args.arch)

    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"arch={arch} threads={threads()} size={args.size} ssaa={args.ssaa} backdrop={args.backdrop} load={load}")
    print(f"{'mesh':>14} {'vertices':>9} {'triangles':>10} {'bvh depth':>10} {'ms/frame':>9} {'load':>5}")
    for name, make, level in CASES:
        rows = glass.benchmark([(name, *make(level))], size=args.size, ssaa=args.ssaa,
                               repeat=5 if args.quick else 30, warmup=2 if args.quick else 5,
                               backdrop=args.backdrop)
        for r in rows:
            print(f"{r['mesh']:>14} {r['vertices']:>9} {r['triangles']:>10} {r['bvh_depth']:>10} "
                  f"{r['ms_per_frame']:>9.1f} {r['load']:>5.2f}")


if __name__ == "__main__":
    main()
