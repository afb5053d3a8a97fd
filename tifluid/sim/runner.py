"""From a preset to a run folder: run.json, metrics.csv, final.ply, frames/, video.mp4.

Every file is written whole (temp name, then rename). SIGINT/SIGTERM stop the run at the end
of the current step with a checkpoint, so `--resume` ends with the same files as an
uninterrupted run. Nothing is written before the preset and mesh have been validated.
"""
from __future__ import annotations

import csv
import io
import json
import platform
import sys
import time
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path

import numpy as np

from tifluid import __version__
from tifluid.kernels import runtime
from tifluid.sim import build
from tifluid.sim import checkpoint
from tifluid.io import files as fileio
from tifluid.io.frames import FrameWriter, frame_path, read_png
from tifluid.io.progress import progress_bar
from tifluid.geometry import metrics
from tifluid.sim import signals
from tifluid.sim.driver import Driver
from tifluid.core import clock
from tifluid.core.errors import BadInput, Diverged, Interrupted, Stopped
from tifluid.config.presets import Preset
from tifluid.models import registry
from tifluid.render import framing
from tifluid.core.state import State
from tifluid.models.paper import factory as paper  # the public Simulation facade is the paper's model

build_mesh = build.build_mesh  # the start mesh (tifluid.sim.build), for the CLI, the viewer and the docs
CHUNK_SECONDS = 0.2  # step in chunks of about this long between looks at signals and outputs


def build_simulation(preset: Preset, vertices=None, faces=None):
    """A tifluid.Simulation of a one-droplet preset (the public facade), from its start mesh."""
    if vertices is None:
        vertices, faces = build.build_mesh(preset)
    return paper.simulation(preset, vertices, faces)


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


def columns(rows) -> list:
    """metrics.csv's columns: step, the shape metrics, droplet, then any model columns in first-seen order."""
    cols = ["step", *metrics.FIELDS, "droplet"]
    for row in rows:
        cols += [k for k in row if k not in cols]
    return cols


def metrics_csv(rows) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    cols = columns(rows)
    writer.writerow(cols)
    for row in rows:
        writer.writerow([repr(float(v)) if isinstance(v, (float, np.floating)) else ("" if v is None else v)
                         for v in (row.get(k, row.get("droplet", 0) if k == "droplet" else None) for k in cols)])
    return buf.getvalue()


def read_metrics_csv(text: str) -> list:
    """`metrics_csv`'s rows back, each value as it was: an int where written as one (a float is
    written with its repr, which always has a '.', an exponent, inf or nan), a float, or None."""
    value = lambda v: None if v == "" else int(v) if str(v).lstrip("-").isdigit() else float(v)
    return [{k: value(v) for k, v in r.items()} for r in csv.DictReader(io.StringIO(text))]


def versions() -> dict:
    return {"tifluid": __version__, "taichi": version("taichi"), "numpy": np.__version__,
            "trimesh": version("trimesh"), "python": platform.python_version(), "platform": platform.platform()}


@contextmanager
def stop_on_signals(flag: dict):
    """SIGINT/SIGTERM set flag["signal"] instead of killing the run mid-file, and ask a long step
    to stop at its next chunk (it then raises Interrupted, the state still at the last whole step)."""
    def handler(signum, _frame):
        flag["signal"] = signum
        runtime.request_stop()

    runtime.clear_stop()
    try:
        with signals.handled_by(handler):
            yield
    finally:  # the request was this run's: a later run or report in the process starts clear
        runtime.clear_stop()


@dataclass
class RunResult:
    out: Path
    status: str  # done | incomplete | diverged | stopped | interrupted | failed
    steps: int  # steps completed
    rows: list = field(default_factory=list)
    exit_code: int = 0
    message: str = ""


def prepare_out(out: Path, overwrite: bool, resume: bool) -> None:
    """Make `out` ready for a run: refuse what must not be replaced or resumed, clear an earlier run's files."""
    if out.exists() and not out.is_dir():
        raise BadInput(f"{out}: exists and is not a folder; expected an output folder")
    frames = out / "frames"  # cleared and written below: never through a link to somewhere else
    if frames.is_symlink() or (frames.exists() and not frames.is_dir()):
        what = "a symbolic link" if frames.is_symlink() else (fileio.describe(frames) or "a file")
        raise BadInput(f"{frames}: is {what}; expected a folder inside {out} (or none) for the frames")
    if overwrite or resume:
        fileio.remove_stale_temps(out)  # left by a killed run; we hold the folder's lock
    if resume:
        ck = out / "checkpoint.npz"
        if ck.exists() or ck.is_symlink():  # one there that is not a file: checkpoint.read says what it is
            return
        try:  # finished already, or never checkpointed?
            record = fileio.read_json(out / "run.json", "a run.json")
        except (OSError, ValueError):
            record = None
        status = record.get("status") if isinstance(record, dict) else None
        if status in ("done", "incomplete", "diverged", "stopped", "failed"):
            raise BadInput(f"{out}: already {'done' if status == 'done' else 'ended'} (run.json: status {status!r} "
                           f"at step {record.get('step')}); nothing to resume; pass --overwrite to run it again")
        raise BadInput(f"{out}: nothing to resume (no checkpoint.npz: set run.checkpoint_every, or stop the run "
                       "with Ctrl-C); run without --resume")
    if out.is_dir() and any(p.name != fileio.LOCK_NAME for p in out.iterdir()):
        if not overwrite:
            raise BadInput(f"{out}: output folder is not empty; pass --overwrite to replace it or --resume to continue")
        for name in ("run.json", "metrics.csv", "final.ply", "video.mp4", "video.gif", "checkpoint.npz"):
            (out / name).unlink(missing_ok=True)
        for png in frames.glob("frame_*.png"):
            png.unlink()


def _frame_due(preset: Preset, state: State, frames: int, dt) -> bool:
    """Relaxations: every frame_every-th step. Models in time (dt): the first step at or after each
    speed/fps of simulated time, so the video plays at simulated time × speed. Frame 0 is the
    start; `frames` is the last frame's index (the frame times passed after the start)."""
    o = preset.output
    if dt is None:
        return state.step % o.frame_every == 0
    return state.time >= (frames + 1) * o.speed / o.fps * (1 - 1e-9)


def _next_stop(preset: Preset, step: int, chunk: int, limit: int, dt) -> int:
    """The next step at which something must happen: a metrics row, a frame, a checkpoint, the end."""
    if dt is not None:
        return step + 1  # frames fall due by simulated time: look after every step
    o, every = preset.output, preset.run.checkpoint_every
    stops = [limit, step + chunk]
    for k in (o.metrics_every or o.frame_every, o.frame_every, every):
        if k:
            stops.append((step // k + 1) * k)
    return max(step + 1, min(stops))


def run(preset: Preset, out, *, overwrite=False, resume=False, progress=True, argv=None) -> RunResult:
    """Run a preset into the folder `out`; returns how it ended (it raises only BadInput)."""
    out = Path(out)
    started, imports = time.perf_counter(), clock.imports_s()
    scene, state = build.scene(preset)  # validation first: nothing is written for a bad preset
    if resume and preset.output.video and not preset.output.frames:
        raise BadInput(f"{preset.source}: [output] frames: --resume rebuilds the video from the frames on disk; "
                       "expected frames = true")
    with fileio.lock_folder(out):  # one tifluid run per folder; BadInput naming the holder's pid
        prepare_out(out, overwrite, resume)
        driver = Driver(preset, scene, state)
        # honest times: imports before run(), building the scene and fields, the first step alone (it
        # compiles or loads the kernels), then steady-state kernel time, metrics, rendering, writing.
        timings = {"import_s": imports, "setup_s": time.perf_counter() - started}
        try:
            return _run(preset, out, driver, resume, progress, argv, started, timings)
        finally:
            driver.close()


def _run(preset, out, driver, resume, progress, argv, started, timings) -> RunResult:
    top = driver.scene.topology
    record = {"status": "running", "step": 0, "steps": driver.limit, "preset": preset.to_dict(),
              "command": list(argv) if argv else None, "versions": versions(), "arch": runtime.current_arch(),
              "threads": runtime.threads(), "dtype": preset.run.dtype, "model": preset.forces.model,
              "mesh": {"vertices": top.n_vertices, "faces": len(top.faces), "edges": len(top.edges),
                       "droplets": top.n_droplets},
              "constants": driver.integrator.constants | {"per_edge": preset.forces.per_edge}}
    book, start = {"rows": driver.rows(), "frames": 0}, driver.state.x  # the camera frames the start
    if resume:
        _restore(out, preset, driver, book)
    # book["frames"]: the last frame's index (0: the start alone), drawn or not
    frames = _frame_sink(preset, out, start, resume_frames=book["frames"] + 1 if resume else 0)
    fileio.write_json(out / "run.json", record)

    flag: dict = {}
    status = "failed"
    timings.update(first_step_s=None, kernel_s=0.0, metrics_s=0.0, render_s=0.0, checkpoint_s=0.0)
    state, every, chunk, limit = driver.state, preset.run.checkpoint_every, 1, driver.limit
    dt = driver.integrator.dt  # a timed model's frames fall due by simulated time
    book["drawn"] = frames is not None
    if frames and not resume:  # frame 0 is the start
        t = time.perf_counter()
        frames.add(0, state.x, driver.faces)
        timings["render_s"] += time.perf_counter() - t
    seconds = driver.duration is not None  # a run to a duration counts simulated time, not its estimated steps
    bar = progress_bar(progress, driver.duration if seconds else driver.limit, state.time if seconds else state.step,
                       seconds=seconds)
    with stop_on_signals(flag):  # also while finishing: a second Ctrl-C must not cut a file short
        t0 = time.perf_counter()
        try:
            while not driver.finished and not flag:
                first = timings["first_step_s"] is None  # alone: it pays for compiling the kernels
                stop = state.step + 1 if first else _next_stop(preset, state.step, chunk, limit, dt)
                before, t = state.step, time.perf_counter()
                try:
                    driver.advance(stop - state.step)
                except Interrupted:  # a signal inside a long step: the state is the last whole step's
                    state = driver.state
                    _checkpoint(out, driver, book)
                    break
                state, limit = driver.state, driver.limit  # a refined neck shortens the step: more of them
                elapsed = time.perf_counter() - t
                if first:
                    timings["first_step_s"] = elapsed
                else:
                    timings["kernel_s"] += elapsed
                    chunk = max(1, int(CHUNK_SECONDS * (state.step - before) / max(elapsed, 1e-9)))
                bar.to(state.time if seconds else state.step)
                frame = _frame_due(preset, state, book["frames"], dt)
                last = driver.finished
                t = time.perf_counter()
                m = preset.output.metrics_every
                if (state.step % m == 0 if m else frame) or last:
                    book["rows"] += driver.rows()
                timings["metrics_s"] += time.perf_counter() - t
                if frame:
                    t = time.perf_counter()
                    book["frames"] += 1
                    if frames:
                        frames.add(book["frames"], state.x, driver.faces)
                    timings["render_s"] += time.perf_counter() - t
                if flag or (every and state.step % every == 0 and not last):
                    t = time.perf_counter()
                    _checkpoint(out, driver, book)
                    timings["checkpoint_s"] += time.perf_counter() - t
            status = "interrupted" if flag else "done"
            if status == "done" and (cut := driver.cut_short()):
                status, record["message"] = "incomplete", cut
                print(f"tifluid: warning: {cut}; the last state is kept", file=sys.stderr)
        except Stopped as exc:
            status, record["stopped_at"], record["reason"] = "stopped", exc.step, str(exc)
            record["message"] = f"stopped at step {exc.step}: {exc}"
        except Diverged as exc:
            status, record["diverged_at"], record["message"] = "diverged", exc.step, str(exc)
        except Exception as exc:  # a fault of the tool's own: run.json says what it was, the caller reports it
            record["message"] = f"step {driver.state.step}: {type(exc).__name__}: {exc}"
            raise
        finally:  # every exit, a failure too, finishes the files in flight and says how it ended
            timings["loop_s"] = time.perf_counter() - t0
            bar.close()
            t = time.perf_counter()
            try:
                if frames:
                    frames.close()
            except BaseException as exc:
                status, record["message"] = "failed", f"finishing the frames: {type(exc).__name__}: {exc}"
                raise
            finally:
                timings["finish_writes_s"] = time.perf_counter() - t
                _finish(out, driver, book, record, status, timings, started)
    code = {"done": 0, "incomplete": 0, "diverged": 3, "stopped": 3, "interrupted": 130}[status]
    return RunResult(out=out, status=status, steps=driver.state.step, rows=book["rows"], exit_code=code,
                     message=record.get("message", ""))


def _finish(out, driver, book, record, status, timings, started) -> None:
    """metrics.csv always; final.ply only when done; run.json with the status and timings
    (status "failed" when a file cannot be written, if run.json itself still can be)."""
    steps = max(driver.state.step - (timings["first_step_s"] is not None), 1)
    timings["kernel_ms_per_step"] = 1000 * timings["kernel_s"] / steps  # steady state: the first step apart
    try:
        fileio.write_text(out / "metrics.csv", metrics_csv(book["rows"]))
        if status in ("done", "incomplete"):
            fileio.write_bytes(out / "final.ply", ply_bytes(driver.state.x, driver.faces))
            (out / "checkpoint.npz").unlink(missing_ok=True)
    except OSError:
        record.update(status="failed", step=driver.state.step, timings=timings, **drawn(driver.preset, book, "failed"))
        with suppress(OSError):  # the disk may be too full for run.json too; the first error is the one to report
            fileio.write_json(out / "run.json", record)
        raise
    timings["total_s"] = time.perf_counter() - started
    record.update(status=status, step=driver.state.step, timings=timings, events=fileio.json_ready(driver.events),
                  **drawn(driver.preset, book, status))
    fileio.write_json(out / "run.json", record)


def drawn(preset: Preset, book: dict, status: str) -> dict:
    """run.json's "frames" (how many were drawn) and, where a video is written, "video": its frames
    and whether it is the whole run's (an interrupted run's video holds the frames so far; --resume
    encodes it again from every frame)."""
    n = book["frames"] + 1 if book.get("drawn") else 0
    o = preset.output
    if not (n and (o.video or o.gif)):
        return {"frames": n}
    names = ["video.mp4"] * o.video + ["video.gif"] * o.gif
    return {"frames": n, "video": {"files": names, "frames": n, "complete": status not in ("interrupted", "failed")}}


def _checkpoint(out: Path, driver: Driver, book: dict) -> None:
    """The whole state (every field, the model's held numbers too), the topology it lives on, the
    driver's event state and the run's bookkeeping."""
    checkpoint.save(out / "checkpoint.npz", driver.scene, driver.state, previous=driver.previous,
                    frames=book["frames"], rows=metrics_csv(book["rows"]), events=json.dumps(fileio.json_ready(driver.events)),
                    driver=driver.event_state())


def _restore(out: Path, preset: Preset, driver: Driver, book: dict) -> None:
    """Continue from checkpoint.npz; the preset must be the one the run started with."""
    try:
        before = fileio.read_json(out / "run.json", "a run.json")["preset"]
    except BadInput as exc:
        raise BadInput(f"{exc}; cannot --resume") from None
    except (OSError, KeyError, TypeError):
        raise BadInput(f"{out}/run.json: missing or unreadable; cannot --resume") from None
    if before != preset.to_dict():
        raise BadInput(f"{out}: the preset differs from the one this run started with; --resume needs the same preset")
    ck = checkpoint.read(out / "checkpoint.npz", max_step=(preset.run.max_steps if driver.duration else driver.limit) - 1)
    if driver.model.capabilities.keeps_mesh and ck["topology"].n_vertices != driver.scene.topology.n_vertices:
        raise BadInput(f"{out / 'checkpoint.npz'}: faces: expected the preset's mesh of "
                       f"{driver.scene.topology.n_vertices} vertices (the {preset.forces.model} model never remeshes)")
    try:
        if not np.array_equal(ck["topology"].faces, driver.scene.topology.faces):  # remeshed or merged since
            # the start: the integrator rebuilds for the checkpoint's topology, then loads every number
            driver.set_scene(driver.scene.with_topology(ck["topology"], ck["droplets"]), ck["state"].clone())
        driver.load(ck["state"])
        driver.restore_events(ck["driver"])
    except BadInput as exc:  # a held number or an event field of the wrong shape
        raise BadInput(f"{out / 'checkpoint.npz'}: {exc}") from None
    try:
        rows = read_metrics_csv(ck["rows"])
    except (ValueError, TypeError, KeyError):
        rows = None
    if not rows or any(r.get("step") is None or not 0 <= r["step"] <= ck["state"].step for r in rows):
        raise BadInput(f"{out / 'checkpoint.npz'}: rows: expected metric rows of steps 0..{ck['state'].step}; "
                       "the file is damaged (start without it)")
    driver.previous, book["frames"], book["rows"], driver.events = ck["previous"], ck["frames"], rows, ck["events"]


class _FrameSink:
    """Renders each frame with one Renderer and hands it to the background FrameWriter."""

    def __init__(self, preset: Preset, out: Path, vertices, resume_frames: int):
        from tifluid.render import raster as render

        r, o = preset.render, preset.output
        self.camera = camera_for(preset, vertices)
        self.renderer = render.Renderer(width=r.width, height=r.height, ssaa=r.ssaa)
        self.style = render_style(preset)
        self.writer = FrameWriter(out, fps=o.fps, frames=o.frames, video=o.video, gif=o.gif)
        # A resumed run's video is re-encoded from the frames already on disk.
        for k in range(resume_frames):
            self.writer.add(k, read_png(frame_path(out, k)), png=False)

    def add(self, index: int, vertices, faces) -> None:
        self.writer.add(index, self.renderer.render(vertices, faces, self.camera, **self.style))

    def close(self) -> None:
        self.writer.close()
        self.renderer.close()


def _frame_sink(preset: Preset, out: Path, vertices, resume_frames: int):
    o = preset.output
    return _FrameSink(preset, out, vertices, resume_frames) if (o.frames or o.video or o.gif) else None


def render_style(preset: Preset) -> dict:
    """The keyword arguments of `Renderer.render` that the preset's [render] sets."""
    r = preset.render
    style = dict(shading=r.shading, wireframe=r.wireframe, background=tuple(r.background), colour=tuple(r.colour),
                 walls=[(w.point, w.normal) for w in preset.walls])  # drawn, with any drop's wetted patch
    if r.shading == "glass":
        env = str(Path(preset.base_dir, r.environment)) if r.environment else None
        style.update(ior=r.ior, tint=tuple(r.tint), bounces=r.bounces, backdrop=r.backdrop, environment=env)
    return style


def camera_for(preset: Preset, vertices):
    """The run's one camera, chosen from the preset and its start alone (so a resumed run's frames
    match): side-on to the lines between its drops, their relative motion and a long start shape
    where [render] azimuth or elevation is "auto", at the distance that keeps the start and every
    drop's path over the run in view (tifluid.render.framing) unless [render] distance is set."""
    from tifluid.render.raster import Camera

    r, specs = preset.render, preset.droplet_specs()
    timed = registry.get(preset.forces.model).capabilities.timed
    centres = [s.center for s in specs]
    velocities = [s.velocity if timed else [0.0, 0.0, 0.0] for s in specs]
    path_c, path_r = framing.droplet_paths(centres, velocities, [s.radius for s in specs],
                                           preset.run.duration if timed else None,
                                           walls=[(w.point, w.normal) for w in preset.walls])
    # margin 1.35 on the start: room for it to bulge (an octasphere's degree-4 vertices move out 18%);
    # a cap on a wall is framed with the exact cap it settles to as well (it spreads or beads)
    start = np.vstack([np.asarray(vertices, np.float64).reshape(-1, 3), *build.settled_caps(preset)])
    paths = framing.path_points(path_c, path_r, framing.SWELL if timed else 1.0)
    up = framing.frame_up(np.vstack([start, paths]), [w.normal for w in preset.walls], r.width, r.height)
    long = framing.long_axis(start)
    lines = [(a, 0.0) for a in framing.event_lines(centres, velocities)]
    # a long start side-on within SLACK degrees; exactly, where a frame's long side is laid along it
    lines += [(long, framing.SLACK if r.width == r.height else 0.0)] if long is not None else []
    azimuth, elevation = r.azimuth, r.elevation
    if azimuth is None or elevation is None:
        azimuth, elevation = framing.side_on_view(lines, up, azimuth, elevation)
    target, distance = framing.fitted_view([(start, 1.35), (paths, 1.1)], azimuth, elevation, up, r.fov,
                                           r.width / r.height)
    cam = Camera(tuple(target.tolist()), azimuth, elevation, distance, r.fov, tuple(up.tolist()))
    if r.distance is not None:
        cam.distance = r.distance
    return cam
