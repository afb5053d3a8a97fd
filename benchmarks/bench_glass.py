"""`tifluid bench`'s glass rows: ms per ray-traced frame at the default settings (adaptive
anti-aliasing), median after a warm-up, upload and refit included."""
import os
import statistics
import time

import numpy as np

from tifluid.kernels.runtime import threads
from tifluid.render.camera import Camera
from tifluid.render.glass import Glass

def benchmark(meshes_, size=300, ssaa=1, repeat=20, warmup=3, adaptive=True, **options) -> list:
    """ms per glass frame (median after warm-up, upload and refit included) for each (name, vertices, faces),
    with the defaults a run renders with (adaptive anti-aliasing on). Each frame moves the vertices
    a little, so the refit does real work."""
    rows = []
    for name, v, f in meshes_:
        v = np.asarray(v, np.float64)
        frames = [v * (1.0 + 0.03 * np.sin(3.0 * v[:, [2]] + 0.7 * k)) for k in range(8)]
        camera = Camera.framing(v, margin=1.35)
        with Glass(size, size, ssaa=ssaa, max_triangles=len(f), adaptive=adaptive) as g:
            times = []
            for k in range(warmup + repeat):
                t0 = time.perf_counter()
                g.render(frames[k % len(frames)], f, camera, **options)
                times.append(time.perf_counter() - t0)
            rows.append({"mesh": name, "vertices": len(v), "triangles": len(f), "size": f"{size}x{size}",
                         "ssaa": ssaa, "adaptive": adaptive, "refined_share": g.refined_share(),
                         "ms_per_frame": 1e3 * statistics.median(times[warmup:]),
                         "bvh_depth": g.depth, "threads": threads(), "load": os.getloadavg()[0]})
    return rows


def bench_rows(quick: bool = False) -> list:
    """The glass rows of `tifluid bench`: the paper's mesh, a 1280-triangle icosphere, a 10k-vertex one."""
    from tifluid.geometry import meshes

    cases = [("octasphere(3)", *meshes.octasphere(3)), ("icosphere(3)", *meshes.icosphere(3)),
             ("icosphere(5)", *meshes.icosphere(5))]
    return benchmark(cases, repeat=5 if quick else 30, warmup=2 if quick else 5)
