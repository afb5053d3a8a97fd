"""From a preset to a run folder: run.json, metrics.csv, final.ply, frames/, video.mp4.

Every file is written whole (temp name, then rename). SIGINT/SIGTERM stop the run at the end
of the current step with a checkpoint, so `--resume` ends with the same files as an
uninterrupted run. Nothing is written before the preset and mesh have been validated.
"""
from __future__ import annotations

import csv
import io
import os
import platform
import signal
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__, _ti, fileio, meshes, metrics, model
from .errors import BadInput, Diverged
from .presets import Preset
from .solver import Simulation

GENERATORS = {
    "octasphere": lambda m: meshes.octasphere(m.level),
    "icosphere": lambda m: meshes.icosphere(m.subdivisions),
    "uv_sphere": lambda m: meshes.uv_sphere(m.rings, m.segments),
    "box": lambda m: meshes.box(m.subdivisions),
    "ellipsoid": lambda m: meshes.ellipsoid(*m.axes, subdivisions=m.subdivisions),
}
BARNES_HUT_FROM = 6000  # "auto" repulsion: Barnes-Hut from here (measured: 0.4x at 2562, 1.9x at 10242)
BYTES_PER_VERTEX = 600  # fields, CSR, numpy copies and metrics temporaries, measured generously


def build_mesh(preset: Preset):
    """The preset's starting surface: generated or loaded, centred, scaled to `radius`, perturbed by `seed`."""
    m = preset.mesh
    if m.kind == "file":
        vertices, faces = meshes.load(preset.mesh_path())
        _check_memory(len(vertices), f"{preset.mesh_path()}")
    else:
        _check_memory(_vertex_count(m), f"{preset.source}: [mesh]")  # before the generator allocates
        vertices, faces = GENERATORS[m.kind](m)
    vertices, faces = meshes.normalised(vertices, faces, m.radius)
    if m.perturb:
        noise = np.random.default_rng(preset.run.seed).normal(size=vertices.shape)
        vertices = vertices + noise * (m.perturb * meshes.edge_lengths(vertices, faces).mean())
    return vertices, faces


def _vertex_count(m) -> int:
    """Vertices a generator will make, known before it allocates anything."""
    if m.kind == "octasphere":
        return 4 * 4**m.level + 2
    if m.kind in ("icosphere", "ellipsoid"):
        return 10 * 4**m.subdivisions + 2
    if m.kind == "box":
        return 12 * 4**m.subdivisions // 2 + 2
    return m.rings * m.segments + 2


def _check_memory(n: int, where: str) -> None:
    try:
        available = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return
    if n * BYTES_PER_VERTEX > available:
        raise BadInput(f"{where}: a mesh of {n} vertices needs about {n * BYTES_PER_VERTEX / 2**30:.1f} GiB; "
                       f"{available / 2**30:.1f} GiB are free")


def constants(preset: Preset, vertices, faces) -> model.Constants:
    """kg, ke, maxdisp (and per-edge 1/ke) from the preset's [forces]."""
    f = preset.forces
    sigma = model.default_sigma(faces) if f.sigma is None else f.sigma
    if f.mode == "raw":
        c = model.Constants(kg=f.kg, ke=f.ke, maxdisp=f.maxdisp)
    else:
        c = model.normalised(vertices, faces, sigma=sigma, mu=f.mu)
    if f.per_edge:
        w = model.per_edge_inv_ke(vertices, faces, c.kg**2, project=f.per_edge_project)
        scale = model.stable_scale(vertices, faces, w, sigma)
        c = model.Constants(kg=c.kg * np.sqrt(scale), ke=c.ke, maxdisp=c.maxdisp, edge_inv_ke=w * scale)
    return c


def build_simulation(preset: Preset, vertices=None, faces=None) -> Simulation:
    if vertices is None:
        vertices, faces = build_mesh(preset)
    c = constants(preset, vertices, faces)
    r = preset.run
    repulsion = preset.forces.repulsion
    if repulsion == "auto":
        repulsion = "barnes-hut" if len(vertices) >= BARNES_HUT_FROM else "direct"
    return Simulation(vertices, faces, kg=c.kg, ke=c.ke, maxdisp=c.maxdisp, box=r.box, dtype=r.dtype,
                      arch=r.arch, edge_inv_ke=c.edge_inv_ke, repulsion=repulsion,
                      theta=preset.forces.theta, threads=r.threads or None)


def ply_bytes(vertices, faces) -> bytes:
    """Binary little-endian PLY with float64 coordinates: exact, and byte-identical for equal input."""
    vertices = np.asarray(vertices, "<f8")
    faces = np.asarray(faces, "<i4")
    header = (f"ply\nformat binary_little_endian 1.0\ncomment tifluid {__version__}\n"
              f"element vertex {len(vertices)}\nproperty double x\nproperty double y\nproperty double z\n"
              f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n")
    face_rows = np.empty(len(faces), dtype=[("n", "u1"), ("v", "<i4", 3)])
    face_rows["n"], face_rows["v"] = 3, faces
    return header.encode("ascii") + vertices.tobytes() + face_rows.tobytes()


def metrics_csv(rows) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(("step", *metrics.FIELDS))
    for row in rows:
        writer.writerow([row["step"]] + [repr(row[k]) if isinstance(row[k], float) else row[k] for k in metrics.FIELDS])
    return buf.getvalue()


def versions() -> dict:
    from importlib.metadata import version

    return {"tifluid": __version__, "taichi": version("taichi"), "numpy": np.__version__,
            "trimesh": version("trimesh"), "python": platform.python_version(), "platform": platform.platform()}


@contextmanager
def stop_on_signals(flag: dict):
    """SIGINT/SIGTERM set flag["signal"] instead of killing the run mid-file."""
    def handler(signum, _frame):
        flag["signal"] = signum

    if threading.current_thread() is not threading.main_thread():  # only the main thread may set handlers
        yield
        return
    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@dataclass
class RunResult:
    out: Path
    status: str  # done | diverged | interrupted
    steps: int  # steps completed
    rows: list = field(default_factory=list)
    exit_code: int = 0
    message: str = ""


def prepare_out(out: Path, overwrite: bool, resume: bool) -> None:
    if out.exists() and not out.is_dir():
        raise BadInput(f"{out}: exists and is not a folder; expected an output folder")
    if resume:
        if not (out / "checkpoint.npz").is_file():
            raise BadInput(f"{out}: nothing to resume (no checkpoint.npz); run without --resume")
        return
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise BadInput(f"{out}: output folder is not empty; pass --overwrite to replace it or --resume to continue")
        for name in ("run.json", "metrics.csv", "final.ply", "video.mp4", "video.gif", "checkpoint.npz"):
            (out / name).unlink(missing_ok=True)
        for png in (out / "frames").glob("frame_*.png"):
            png.unlink()


def relaxation(sim: Simulation, faces, until: int, previous):
    """Step `sim` up to step `until`, yielding (vertices, metrics row) after each step.
    `previous` is the state before the next step. Raises Diverged."""
    while sim.step_count < until:
        sim.step()
        v = sim.vertices
        yield v, metrics.shape_metrics(v, faces, previous, sim.edges) | {"step": sim.step_count}
        previous = v


def run(preset: Preset, out, *, overwrite=False, resume=False, progress=True, argv=None) -> RunResult:
    """Run a preset into the folder `out`; returns how it ended (it raises only BadInput)."""
    out = Path(out)
    vertices, faces = build_mesh(preset)  # validation first: nothing is written for a bad preset
    if resume and preset.output.video and not preset.output.frames:
        raise BadInput(f"{preset.source}: [output] frames: --resume rebuilds the video from the frames on disk; "
                       "expected frames = true")
    prepare_out(out, overwrite, resume)
    started = time.perf_counter()
    sim = build_simulation(preset, vertices, faces)
    try:
        return _run(preset, out, sim, vertices, faces, resume, progress, argv, started)
    finally:
        sim.close()


def _run(preset, out, sim, vertices, faces, resume, progress, argv, started) -> RunResult:
    record = {"status": "running", "step": 0, "steps": preset.run.steps, "preset": preset.to_dict(),
              "command": list(argv) if argv else None, "versions": versions(), "arch": sim.arch,
              "threads": _ti.threads(), "dtype": sim.dtype,
              "mesh": {"vertices": len(vertices), "faces": len(faces), "edges": len(sim.edges)},
              "constants": {"kg": sim.kg, "ke": sim.ke, "maxdisp": sim.maxdisp,
                            "per_edge": preset.forces.per_edge}}
    state = {"rows": [metrics.shape_metrics(vertices, faces) | {"step": 0}], "frames": 0, "prev": vertices}
    if resume:
        _restore(out, preset, sim, state)
    frames = _frame_sink(preset, out, vertices, faces, resume_frames=state["frames"])
    fileio.write_json(out / "run.json", record)

    flag: dict = {}
    status, timings = "failed", {"loop_s": 0.0, "render_s": 0.0}
    bar = progress_bar(progress, preset.run.steps, sim.step_count)
    every = preset.run.checkpoint_every
    with stop_on_signals(flag):  # also while finishing: a second Ctrl-C must not cut a file short
        t0 = time.perf_counter()
        try:
            for v, row in relaxation(sim, faces, preset.run.steps, state["prev"]):
                state["rows"].append(row)
                state["prev"] = v
                if frames and sim.step_count % preset.output.frame_every == 0:
                    t = time.perf_counter()
                    frames.add(state["frames"], v)
                    state["frames"] += 1
                    timings["render_s"] += time.perf_counter() - t
                bar.update(1)
                if flag or (every and sim.step_count % every == 0 and sim.step_count < preset.run.steps):
                    _checkpoint(out, sim, state)
                if flag:
                    break
            status = "interrupted" if flag else "done"
        except Diverged as exc:
            status, record["diverged_at"], record["message"] = "diverged", exc.step, str(exc)
        finally:  # every exit, a failure too, finishes the files in flight and says how it ended
            timings["loop_s"] = time.perf_counter() - t0
            bar.close()
            t = time.perf_counter()
            try:
                if frames:
                    frames.close()
            except BaseException:
                status = "failed"
                raise
            finally:
                timings["finish_writes_s"] = time.perf_counter() - t
                _finish(out, sim, faces, state, record, status, timings, started)
    code = {"done": 0, "diverged": 3, "interrupted": 130}[status]
    return RunResult(out=out, status=status, steps=sim.step_count, rows=state["rows"], exit_code=code,
                     message=record.get("message", ""))


def _finish(out, sim, faces, state, record, status, timings, started) -> None:
    """metrics.csv always; final.ply only when done; run.json with the status and timings."""
    fileio.write_text(out / "metrics.csv", metrics_csv(state["rows"]))
    if status == "done":
        fileio.write_bytes(out / "final.ply", ply_bytes(sim.vertices, faces))
        (out / "checkpoint.npz").unlink(missing_ok=True)
    timings["total_s"] = time.perf_counter() - started
    timings["ms_per_step"] = 1000 * (timings["loop_s"] - timings["render_s"]) / max(sim.step_count, 1)
    record.update(status=status, step=sim.step_count, frames=state["frames"], timings=timings)
    fileio.write_json(out / "run.json", record)


def _checkpoint(out: Path, sim: Simulation, state: dict) -> None:
    buf = io.BytesIO()
    np.savez(buf, step=sim.step_count, positions=sim.pos.to_numpy(), prev=state["prev"], frames=state["frames"],
             rows=np.frombuffer(metrics_csv(state["rows"]).encode(), dtype=np.uint8))
    fileio.write_bytes(out / "checkpoint.npz", buf.getvalue())


def _restore(out: Path, preset: Preset, sim: Simulation, state: dict) -> None:
    """Continue from checkpoint.npz; the preset must be the one the run started with."""
    import json

    try:
        before = json.loads((out / "run.json").read_text())["preset"]
    except (OSError, ValueError, KeyError):
        raise BadInput(f"{out}/run.json: missing or unreadable; cannot --resume") from None
    if before != preset.to_dict():
        raise BadInput(f"{out}: the preset differs from the one this run started with; --resume needs the same preset")
    with np.load(out / "checkpoint.npz") as ck:
        sim.set_vertices(ck["positions"])
        sim.step_count = int(ck["step"])
        state["prev"], state["frames"] = ck["prev"], int(ck["frames"])
        text = ck["rows"].tobytes().decode()
    reader = csv.DictReader(io.StringIO(text))
    state["rows"] = [{"step": int(r["step"]), **{k: (int(r[k]) if k == "inverted_faces" else float(r[k]))
                                                  for k in metrics.FIELDS}} for r in reader]


class _NoProgress:
    def update(self, n):
        pass

    def close(self):
        pass


def progress_bar(enabled: bool, total: int, initial: int = 0, desc: str | None = None):
    """A tqdm bar on stderr (stdout is for data), or one that does nothing."""
    if not enabled:
        return _NoProgress()
    if not sys.stderr.isatty():  # a log file or CI: a line every 10%, not \r updates
        from .progress import PlainProgress

        return PlainProgress(total, initial, desc)
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, file=sys.stderr, unit="step", dynamic_ncols=True,
                leave=False)


class _FrameSink:
    """Renders each frame with one Renderer and hands it to the background FrameWriter."""

    def __init__(self, preset: Preset, out: Path, vertices, faces, resume_frames: int):
        from . import frames, render

        r, o = preset.render, preset.output
        self.faces = faces
        self.camera = camera_for(preset, vertices)
        self.renderer = render.Renderer(width=r.width, height=r.height, ssaa=r.ssaa)
        self.style = render_style(preset)
        self.writer = frames.FrameWriter(out, fps=o.fps, frames=o.frames, video=o.video, gif=o.gif)
        # A resumed run's video is re-encoded from the frames already on disk.
        for k in range(resume_frames):
            self.writer.add(k, frames.read_png(frames.frame_path(out, k)), png=False)

    def add(self, index: int, vertices) -> None:
        self.writer.add(index, self.renderer.render(vertices, self.faces, self.camera, **self.style))

    def close(self) -> None:
        self.writer.close()
        self.renderer.close()


def _frame_sink(preset: Preset, out: Path, vertices, faces, resume_frames: int):
    o = preset.output
    return _FrameSink(preset, out, vertices, faces, resume_frames) if (o.frames or o.video or o.gif) else None


def render_style(preset: Preset) -> dict:
    """The keyword arguments of `Renderer.render` that the preset's [render] sets."""
    r = preset.render
    style = dict(shading=r.shading, wireframe=r.wireframe, background=tuple(r.background), colour=tuple(r.colour))
    if r.shading == "glass":
        env = str(Path(preset.base_dir, r.environment)) if r.environment else None
        style.update(ior=r.ior, tint=tuple(r.tint), bounces=r.bounces, backdrop=r.backdrop, environment=env)
    return style


def camera_for(preset: Preset, vertices):
    """The preset's camera: orbit angles and fov from [render]; distance auto-frames the start."""
    from .render import Camera

    r = preset.render
    # margin 1.35: room for the start to bulge (an octasphere's degree-4 vertices move out 18%)
    cam = Camera.framing(vertices, azimuth=r.azimuth, elevation=r.elevation, fov=r.fov, margin=1.35,
                         aspect=r.width / r.height)
    if r.distance is not None:
        cam.distance = r.distance
    return cam
