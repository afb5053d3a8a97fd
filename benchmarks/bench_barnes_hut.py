"""Barnes–Hut repulsion against the direct O(N^2) Taichi sum on icospheres, side by side.

    python benchmarks/bench_barnes_hut.py [--quick] [--arch cpu|gpu] [--threads T] [--theta X] [--reps R]
    python -m tifluid_bench.bench_barnes_hut ...   # the same, from an install

For each N: the best of R (default 5) timed calls of each method (after one untimed call that compiles), the
speed-up, and the RMS / largest per-vertex relative error of the f32 Barnes–Hut forces against the
float64 numpy direct sum (on all vertices up to N = 10242, on 2000 seeded random vertices above).
N = 655362 is Barnes–Hut only and skipped with --quick. Best-of-R, because the machine may be shared.
`tifluid bench` times both methods per step; this adds the larger N and the accuracy of the forces.
"""
import argparse
import time

import numpy as np
import trimesh

from tifluid.kernels.runtime import init, threads, ti

SUBDIVISIONS = (4, 5, 6, 7, 8)       # 2562, 10242, 40962, 163842, 655362 vertices
DIRECT_MAX_N = 200_000               # no direct sum above this (N = 655362 would take ~1 min a call)
SAMPLE = 2000


@ti.kernel
def direct_taichi(pos: ti.template(), out: ti.template(), kg2: ti.f32, eps2: ti.f32):
    """The plain all-pairs sum: softening eps2 makes j = i add 0 without a branch."""
    for i in pos:
        p = pos[i]
        f = ti.Vector.zero(ti.f32, 3)
        for j in range(pos.shape[0]):
            d = p - pos[j]
            f += d * (1.0 / (d.dot(d) + eps2))
        out[i] = kg2 * f


def best_ms(fn, reps):
    fn()
    ti.sync()  # compile and warm up
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        ti.sync()
        times.append(time.perf_counter() - t)
    return 1e3 * min(times)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="skip N = 655362")
    ap.add_argument("--arch", default="cpu", choices=["cpu", "gpu"])
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--theta", type=float, default=None, help="default: the module's")
    ap.add_argument("--reps", type=int, default=5, help="timed calls (the direct sum: 2 above 100k)")
    args = ap.parse_args(argv)
    arch = init(args.arch, args.threads)
    from tifluid.kernels.barnes_hut import DEFAULT_THETA, BarnesHutRepulsion
    from tifluid.models.paper.constants import repulsion_numpy as direct_repulsion_numpy

    theta = DEFAULT_THETA if args.theta is None else args.theta
    subs = SUBDIVISIONS[:-1] if args.quick else SUBDIVISIONS
    print(f"arch={arch} threads={threads() if arch == 'x64' else '-'} theta={theta} f32, best of {args.reps}")
    print(f"{'N':>8} {'direct ms':>10} {'BH ms':>8} {'speed-up':>8} {'RMS rel err':>11} {'max rel err':>11}  errors on")
    kg2 = 1.0
    for sub in subs:
        v = np.asarray(trimesh.creation.icosphere(subdivisions=sub, radius=1.0).vertices)
        n = len(v)
        pos, out = ti.Vector.field(3, ti.f32, shape=n), ti.Vector.field(3, ti.f32, shape=n)
        pos.from_numpy(v.astype(np.float32))

        bh = BarnesHutRepulsion(n, theta=theta)
        bh_ms = best_ms(lambda: bh.compute(pos, out, kg2), args.reps)
        f_bh = out.to_numpy().astype(np.float64)
        bh.close()

        direct_ms = float("nan")
        if n <= DIRECT_MAX_N:
            eps2 = 1e-20  # far below any squared vertex spacing here, so only j = i feels it
            direct_ms = best_ms(lambda: direct_taichi(pos, out, kg2, eps2), args.reps if n < 100_000 else min(args.reps, 2))

        targets = np.arange(n) if n <= 10242 else np.random.default_rng(0).choice(n, SAMPLE, replace=False)
        ref = direct_repulsion_numpy(v, kg2, targets=targets)
        f = f_bh[targets]
        rms = np.sqrt(((f - ref) ** 2).sum(1).mean() / (ref ** 2).sum(1).mean())
        worst = (np.linalg.norm(f - ref, axis=1) / np.linalg.norm(ref, axis=1)).max()
        where = "all" if len(targets) == n else f"{len(targets)} sampled"
        speedup = direct_ms / bh_ms
        d_txt = f"{direct_ms:10.1f}" if direct_ms == direct_ms else f"{'-':>10}"
        s_txt = f"{speedup:8.1f}" if speedup == speedup else f"{'-':>8}"
        print(f"{n:8d} {d_txt} {bh_ms:8.1f} {s_txt} {rms:11.2e} {worst:11.2e}  {where}", flush=True)


if __name__ == "__main__":
    main()
