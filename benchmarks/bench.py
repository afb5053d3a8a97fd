"""`tifluid bench`: every speed figure measured side by side in one invocation.

Rows: ms per step of the direct and Barnes-Hut repulsion at growing N (and the direct
kernel's pair interactions per second), thread scaling (1 thread vs all, each in its own
process since Taichi fixes its thread count at start-up), a numpy reference step, networkx /
igraph Fruchterman-Reingold on the same mesh graph when installed, raster and glass ms per
frame, the viewer's frames per second, and the paper preset end to end.
"""
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from tifluid.io import files as fileio
from tifluid.geometry import meshes
from tifluid.models.paper import constants as model

FULL_SIZES = (258, 2562, 10242, 40962, 163842)
QUICK_SIZES = (258, 2562, 10242)
BH_ONLY_SIZES = (655362,)
ICO_SUBDIVISIONS = {642: 3, 2562: 4, 10242: 5, 40962: 6, 163842: 7, 655362: 8}


def timed(fn, min_seconds=0.5, max_calls=100) -> float:
    """Best seconds per call after one warm-up call (which also compiles kernels). The best, not
    the median: on a shared machine other work only ever adds time."""
    fn()
    samples, start = [], time.perf_counter()
    while len(samples) < max_calls and (len(samples) < 3 or time.perf_counter() - start < min_seconds):
        t = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t)
        if samples[-1] > 2 * min_seconds:
            break  # slow cases: one timed call is enough
    return min(samples)


def droplet(n: int):
    """The paper's octasphere at 258 vertices, else the icosphere with n vertices."""
    v, f = meshes.octasphere(3) if n == 258 else meshes.icosphere(ICO_SUBDIVISIONS[n])
    return v, f, model.normalised(v, f)


def step_ms(n: int, repulsion: str, min_seconds: float = 0.5) -> float:
    from tifluid.kernels.solver import Simulation

    v, f, c = droplet(n)
    sim = Simulation(v, f, kg=c.kg, ke=c.ke, maxdisp=c.maxdisp, repulsion=repulsion)
    try:
        return 1000 * timed(sim.step, min_seconds=min_seconds, max_calls=500)
    finally:
        sim.close()


def relaxation_agreement(n: int = 10242, steps: int = 500) -> dict:
    """Largest relative difference of the final shape metrics, Barnes-Hut against direct."""
    from tifluid.geometry.metrics import shape_metrics
    from tifluid.kernels.solver import Simulation

    v, f, c = droplet(n)
    v = v * np.array([1.0, 1.0, 1.3])  # a stretched start, so the relaxation has work to do
    final = {}
    for repulsion in ("direct", "barnes-hut"):
        sim = Simulation(v, f, kg=c.kg, ke=c.ke, maxdisp=c.maxdisp, repulsion=repulsion)
        sim.step(steps)
        final[repulsion] = shape_metrics(sim.vertices, f)
        sim.close()
    keys = ("sphericity", "axis_ratio", "pole_ratio", "radius_deviation", "edge_cv", "volume")
    return {"n": n, "steps": steps, "max_rel_diff": max(abs(final["barnes-hut"][k] / final["direct"][k] - 1)
                                                         for k in keys)}


def numpy_step_ms(n: int) -> float:
    """The paper's step in plain float64 numpy (repulsion chunked, springs vectorised)."""
    v, f, c = droplet(n)
    e = meshes.edges(f)

    def step():
        disp = model.repulsion_numpy(v, c.kg**2)
        d = v[e[:, 0]] - v[e[:, 1]]
        pull = d * (np.linalg.norm(d, axis=1, keepdims=True) / c.ke)
        np.add.at(disp, e[:, 0], -pull)
        np.add.at(disp, e[:, 1], pull)
        length = np.linalg.norm(disp, axis=1, keepdims=True)
        return v + disp / length * np.minimum(length, c.maxdisp)

    return 1000 * timed(step, max_calls=5)


def graph_layout_ms(n: int) -> dict:
    """ms per Fruchterman-Reingold iteration in networkx and igraph (3-D), where installed."""
    _, f, _ = droplet(n)
    e = meshes.edges(f)
    out = {}
    try:
        import networkx as nx

        g = nx.Graph()
        g.add_edges_from(e.tolist())
        iters = 5
        out["networkx"] = 1000 * timed(lambda: nx.spring_layout(g, dim=3, iterations=iters, seed=1),
                                       max_calls=3) / iters
    except ImportError:
        pass
    try:
        import igraph

        g = igraph.Graph(n=int(e.max()) + 1, edges=e.tolist())
        iters = 20
        out["igraph"] = 1000 * timed(lambda: g.layout_fruchterman_reingold(dim=3, niter=iters), max_calls=3) / iters
    except ImportError:
        pass
    return out


def raster_ms(triangles_subdiv: int = 3, size: int = 300) -> float:
    from tifluid.render.raster import Camera, Renderer

    v, f = meshes.icosphere(triangles_subdiv)
    renderer = Renderer(width=size, height=size)
    cam = Camera.framing(v)
    try:
        return 1000 * timed(lambda: renderer.render(v, f, cam))
    finally:
        renderer.close()


def viewer_fps(quick: bool) -> dict:
    """The interactive loop (one step + one 300x300 render a frame), without a window: {N: fps}."""
    from tifluid.config import presets
    from tifluid.app.view_fps import fps_rows

    rows = fps_rows(presets.load("paper"), frames=60 if quick else 200, max_seconds=3 if quick else 10)
    return {n: fps for _, n, fps in rows}


def threads_worker(n: int, threads: int) -> None:
    """Run in a child process: print the direct ms/step with `threads` CPU threads."""
    from tifluid.kernels import runtime

    runtime.init("cpu", threads)
    print(json.dumps({"ms": step_ms(n, "direct", min_seconds=2.0)}))


def thread_scaling(n: int, rounds: int = 2) -> dict:
    """1 thread against all, each in a fresh process (Taichi fixes its thread count at start),
    alternated `rounds` times; the best of each counts, since a shared machine only adds noise."""
    def child(threads):
        proc = subprocess.run([sys.executable, "-m", "tifluid_bench.bench", "worker", str(n), str(threads)],
                              capture_output=True, text=True, timeout=600)
        return json.loads(proc.stdout.strip().splitlines()[-1])["ms"]

    every = os.cpu_count() or 1
    times = {1: [], every: []}
    for _ in range(rounds):
        for threads in times:
            times[threads].append(child(threads))
    one, all_ = min(times[1]), min(times[every])
    return {"n": n, "threads": every, "ms_1_thread": one, "ms_all_threads": all_, "speedup": one / all_}


def paper_run_s() -> float:
    """The whole paper preset (100 steps + 100 PNG frames + MP4), kernels already compiled."""
    from tifluid.config import presets
    from tifluid.sim import runner

    preset = presets.load("paper")
    with tempfile.TemporaryDirectory() as tmp:
        runner.run(preset, os.path.join(tmp, "warm"), progress=False)  # compile and cache kernels
        start = time.perf_counter()
        runner.run(preset, os.path.join(tmp, "paper"), progress=False)
        return time.perf_counter() - start


def first_use_worker() -> None:
    """Run in a fresh process: ms to the first step of a first Simulation, and the slowest first
    step of nine more made while all stay alive (they share the first one's compiled kernels); the
    same for ten Renderers' first frames (300x300) and ten Glasses' (100x100)."""
    from tifluid.render.glass import Glass
    from tifluid.render.raster import Renderer
    from tifluid.kernels.solver import Simulation

    v, f, c = droplet(258)
    kinds = {"simulation": (lambda: Simulation(v, f, kg=c.kg, ke=c.ke, maxdisp=c.maxdisp), lambda s: s.step()),
             "renderer": (lambda: Renderer(300, 300), lambda r: r.render(v, f)),
             "glass": (lambda: Glass(100, 100), lambda g: g.render(v, f))}
    out = {}
    for kind, (make, use) in kinds.items():
        alive, ms = [], []
        for _ in range(10):
            t = time.perf_counter()
            alive.append(make())
            use(alive[-1])
            ms.append(1000 * (time.perf_counter() - t))
        out[f"first_{kind}_ms"], out[f"second_{kind}_ms"] = ms[0], max(ms[1:])
        for obj in alive:
            obj.close()
    print(json.dumps(out))


def first_use(runs: int = 5) -> dict:
    """First-use costs, each in a fresh process with Taichi's warm disk cache: the worker above, and
    the whole `tifluid run presets/paper.toml` command (wall time, median of `runs`)."""
    proc = subprocess.run([sys.executable, "-m", "tifluid_bench.bench", "first-use"], capture_output=True, text=True,
                          timeout=600)
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    walls = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(runs + 1):  # the first run only warms the disk cache
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "tifluid", "run", "paper", "--out", os.path.join(tmp, str(k)),
                            "--quiet"], capture_output=True, timeout=600, check=True)
            walls.append(time.perf_counter() - t)
    out["paper_command_s"] = float(np.median(walls[1:]))
    return out


def measure(quick: bool = False, log=lambda msg: None) -> dict:
    sizes = QUICK_SIZES if quick else FULL_SIZES
    result: dict = {"cpu_count": os.cpu_count(), "load_average": os.getloadavg()[0], "steps": []}
    log("first use")
    result["first_use"] = first_use(3 if quick else 5)
    for n in sizes + (() if quick else BH_ONLY_SIZES):
        log(f"step N={n}")
        row = {"n": n, "direct_ms": None if n in BH_ONLY_SIZES else step_ms(n, "direct")}
        try:
            row["barnes_hut_ms"] = step_ms(n, "barnes-hut")
        except ImportError:
            row["barnes_hut_ms"] = None
        if row["direct_ms"]:
            row["pairs_per_s"] = n * n / (row["direct_ms"] / 1000)
        if n <= 10242:
            row["numpy_ms"] = numpy_step_ms(n)
        if n <= 2562:
            row.update({f"{k}_ms_per_iter": v for k, v in graph_layout_ms(n).items()})
        result["steps"].append(row)
    if not quick:
        log("Barnes-Hut vs direct, 500-step relaxation")
        result["relaxation"] = relaxation_agreement()
    log("thread scaling")
    result["threads"] = thread_scaling(10242, rounds=1 if quick else 3)
    log("raster")
    result["raster_ms_1280_tris_300px"] = raster_ms(3, 300)
    log("viewer fps")
    result["viewer_fps"] = viewer_fps(quick)
    log("glass")
    from tifluid_bench.bench_glass import bench_rows

    result["glass"] = bench_rows(quick)
    log("paper run")
    result["paper_run_s"] = paper_run_s()
    from tifluid_bench import bench_physics

    result["physics"] = bench_physics.measure(quick, log)
    return result


def _fmt(x, unit="") -> str:
    if x is None:
        return "—"
    return f"{x / 1e9:.2f} G{unit}" if unit == "pairs/s" else f"{x:.2f}{unit}"


def table(result: dict) -> str:
    lines = [f"tifluid bench: {result['cpu_count']} cores, load average {result['load_average']:.2f}; "
             "simulation times are the best of repeated calls, glass the median", "",
             _first_use_line(result["first_use"]), "", "steady state, ms per step:",
             f"{'N':>8} {'direct ms':>10} {'BH ms':>9} {'BH speed-up':>11} {'direct pairs/s':>15} {'numpy ms':>9}"]
    for r in result["steps"]:
        speedup = r["direct_ms"] / r["barnes_hut_ms"] if r.get("direct_ms") and r.get("barnes_hut_ms") else None
        lines.append(f"{r['n']:>8} {_fmt(r['direct_ms']):>10} {_fmt(r.get('barnes_hut_ms')):>9} "
                     f"{_fmt(speedup, 'x'):>11} {_fmt(r.get('pairs_per_s'), 'pairs/s'):>15} {_fmt(r.get('numpy_ms')):>9}")
        for lib in ("networkx", "igraph"):
            if f"{lib}_ms_per_iter" in r:
                lines.append(f"{'':>8} {lib} FR 3-D: {r[f'{lib}_ms_per_iter']:.2f} ms/iteration "
                             f"({r[f'{lib}_ms_per_iter'] / r['direct_ms']:.0f}x the direct step)")
    t = result["threads"]
    if "relaxation" in result:
        r = result["relaxation"]
        lines += ["", f"Barnes-Hut vs direct after {r['steps']} steps at N={r['n']}: "
                      f"final shape metrics differ by at most {r['max_rel_diff']:.1e} (relative)"]
    lines += ["", f"threads at N={t['n']}: 1 thread {t['ms_1_thread']:.2f} ms, {t['threads']} threads "
                  f"{t['ms_all_threads']:.2f} ms: {t['speedup']:.2f}x",
              f"raster, 1280 triangles at 300x300: {result['raster_ms_1280_tris_300px']:.2f} ms/frame",
              "viewer loop (step + 300x300 render): " + ", ".join(
                  f"{fps:.0f} fps at N={n}" for n, fps in result["viewer_fps"].items())]
    lines += [f"glass {g['size']}, {g['mesh']} ({g['triangles']} triangles): {g['ms_per_frame']:.1f} ms/frame"
              for g in result["glass"]]
    lines.append(f"paper preset end to end (100 steps, 100 PNGs, MP4): {result['paper_run_s']:.2f} s")
    from tifluid_bench.bench_physics import lines as physics_lines

    lines += [""] + [f"{what}: {figure}" for what, figure in physics_lines(result.get("physics", {}))]
    return "\n".join(lines)


def _first_use_line(u: dict) -> str:
    return (f"first use (fresh process, warm disk cache): Simulation to its first step {u['first_simulation_ms']:.0f} ms, "
            f"nine more alive beside it at most {u['second_simulation_ms']:.1f} ms each; Renderer to its first frame {u['first_renderer_ms']:.0f} ms, "
            f"nine more alive at most {u['second_renderer_ms']:.1f} ms; Glass (100x100) {u.get('first_glass_ms', float('nan')):.0f} ms, "
            f"nine more alive at most {u.get('second_glass_ms', float('nan')):.1f} ms; `tifluid run paper` {u['paper_command_s']:.2f} s (median)")


def _log(quiet: bool):
    return (lambda msg: None) if quiet else (lambda msg: print(f"bench: {msg}", file=sys.stderr, flush=True))


def run(quick: bool = False, json_path=None, quiet: bool = False) -> str:
    result = measure(quick, log=_log(quiet))
    if json_path:
        fileio.write_json(json_path, result)
    return table(result)


def markdown_table(result: dict) -> str:
    """The README's speed table: the figures of one `measure` as Markdown, with the machine."""
    import platform

    steps = {r["n"]: r for r in result["steps"]}
    direct = " / ".join(_fmt(r.get("direct_ms")) for r in steps.values())
    numpy_ = " / ".join(_fmt(r.get("numpy_ms")) for r in steps.values() if r.get("numpy_ms"))
    bh = " / ".join(_fmt(r.get("barnes_hut_ms")) for r in steps.values())
    t = result["threads"]
    rows = [
        ("what", "figure"),
        (f"direct step (all pairs), N = {' / '.join(map(str, steps))}", f"{direct} ms (numpy float64: {numpy_} ms)"),
        ("direct kernel throughput, largest direct N",
         _fmt(max((r["pairs_per_s"] for r in steps.values() if r.get("pairs_per_s")), default=None), "pairs/s")),
        (f"threads, N = {t['n']}", f"1 thread {t['ms_1_thread']:.2f} ms, {t['threads']} threads "
                                   f"{t['ms_all_threads']:.2f} ms: {t['speedup']:.2f}x"),
        (f"Barnes-Hut step, N = {' / '.join(map(str, steps))}", f"{bh} ms"),
        ("rasteriser, 300x300, 1280 triangles", f"{result['raster_ms_1280_tris_300px']:.2f} ms per frame"),
        ("glass, 300x300 (adaptive anti-aliasing), " + " / ".join(str(g["triangles"]) for g in result["glass"])
         + " triangles", " / ".join(f"{g['ms_per_frame']:.0f}" for g in result["glass"]) + " ms per frame"),
        ("interactive loop, " + " / ".join(map(str, result["viewer_fps"])) + " vertices",
         " / ".join(f"{fps:.0f}" for fps in result["viewer_fps"].values()) + " frames per second"),
        ("`paper` preset end to end (100 steps, 100 PNGs, MP4)", f"{result['paper_run_s']:.2f} s"),
        ("first use, fresh process, warm disk cache", _first_use_line(result["first_use"]).split(": ", 1)[1]),
    ]
    from tifluid_bench.bench_physics import lines as physics_lines

    rows += physics_lines(result.get("physics", {}))
    if "relaxation" in result:
        r = result["relaxation"]
        rows.insert(5, (f"Barnes-Hut vs direct, {r['steps']} steps at N = {r['n']}",
                        f"final shape metrics within {r['max_rel_diff']:.1e}"))
    lines = [f"| {a} | {b} |" for a, b in rows]
    lines.insert(1, "|---|---|")
    machine = (f"{platform.system()} {platform.machine()}, {result['cpu_count']} cores, load average "
               f"{result['load_average']:.2f}, Python {platform.python_version()}")
    return "\n".join(lines) + f"\n\nMeasured by `tifluid bench{'' if 'relaxation' in result else ' --quick'} " \
                              f"--markdown` on {machine}."


def markdown(quick: bool = False, json_path=None, quiet: bool = False) -> str:
    result = measure(quick, log=_log(quiet))
    if json_path:
        fileio.write_json(json_path, result)
    return markdown_table(result)


if __name__ == "__main__":
    if sys.argv[1:] == ["first-use"]:
        first_use_worker()
    elif len(sys.argv) == 4 and sys.argv[1] == "worker":
        threads_worker(int(sys.argv[2]), int(sys.argv[3]))
