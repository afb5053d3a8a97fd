"""Faults: full disks, a failing ffmpeg, stale temporaries, two runs into one folder, signals at start-up.

A failed write leaves the previous file or none, never a partial file renamed into place; the
error is one line naming the file, exit code 1; run.json says "failed" where it can be written.
"""
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import imageio.v3 as iio
import pytest

from tifluid.io import files as fileio
from tifluid.app.cli import main
from tifluid.core.errors import BadInput

FAST = ["--set", "mesh.level=2", "--set", "render.width=48", "--set", "render.height=48", "--quiet"]
LONG = ["--steps", "10000000", "--set", "output.frames=false", "--set", "output.video=false", "--quiet"]


def temporaries(folder: Path) -> list:
    return [p for p in folder.rglob(".*") if ".tmp" in p.name]


def whole_files(folder: Path) -> None:
    """Every file tifluid left is readable as what it claims to be."""
    for p in folder.rglob("*.png"):
        iio.imread(p)
    for p in folder.rglob("*.json"):
        json.loads(p.read_text())
    for p in folder.rglob("video.mp4"):
        import imageio_ffmpeg

        assert sum(1 for _ in imageio_ffmpeg.read_frames(str(p))) > 1


class FullDisk:
    """Stands in for `open` in tifluid.io.files: writing a file whose final name starts with `stem`
    writes half the bytes, then raises ENOSPC, as a full disk does."""

    def __init__(self, stem: str):
        self.stem, self.hits = stem, 0

    def __call__(self, path, mode="r", *args, **kwargs):
        f = open(path, mode, *args, **kwargs)
        if "w" in mode and Path(path).name.startswith(f".{self.stem}."):
            self.hits += 1
            return _HalfWriter(f)
        return f


class _HalfWriter:
    def __init__(self, f):
        self.f = f

    def write(self, data):
        self.f.write(data[: len(data) // 2])
        self.f.flush()
        raise OSError(errno.ENOSPC, "No space left on device")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.f.close()


def test_a_failed_write_keeps_the_previous_file(tmp_path, monkeypatch):
    path = tmp_path / "metrics.csv"
    fileio.write_text(path, "old\n")
    monkeypatch.setattr(fileio, "open", FullDisk("metrics"), raising=False)
    with pytest.raises(OSError) as info:
        fileio.write_text(path, "new " * 1000)
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(path)  # the file, not the temporary
    assert path.read_text() == "old\n" and temporaries(tmp_path) == []


@pytest.mark.parametrize("stem, extra", [
    ("frame_00005", []),                                        # a PNG, written on a pool thread
    ("metrics", []),
    ("final", []),                                              # the run had finished its steps
    ("checkpoint", ["--set", "run.checkpoint_every=4"]),
    ("run", []),                                                # the very first file: nothing can say "failed"
])
def test_a_full_disk_fails_the_run_with_one_line(stem, extra, tmp_path, monkeypatch, capsys):
    disk = FullDisk(stem)
    monkeypatch.setattr(fileio, "open", disk, raising=False)
    out = tmp_path / "out"
    code = main(["run", "paper", "--steps", "12", "--out", str(out), "--set", "output.video=false", *FAST, *extra])
    stdout, stderr = capsys.readouterr()
    assert code == 1 and disk.hits >= 1 and stdout == ""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0]
    assert f"{out}/" in lines[0] and f"/{stem}." in lines[0]       # names the file being written
    assert temporaries(out) == []
    assert not [p for p in out.rglob(f"{stem}.*")]                  # no half file under the real name
    whole_files(out)
    if stem != "run":
        assert json.loads((out / "run.json").read_text())["status"] == "failed"
    assert not (out / ".lock").exists()


FAKE_FFMPEG = {  # an ffmpeg that fails as on a full disk: after reading every frame, or after a few bytes
    "at the end": 'head -c 8192 > "$out"; cat > /dev/null\n',
    "midway": 'head -c 100 > "$out"\n',
}


@pytest.mark.parametrize("when", FAKE_FFMPEG)
def test_a_failing_ffmpeg_never_leaves_a_video(when, tmp_path, monkeypatch, capsys):
    import imageio_ffmpeg

    script = tmp_path / "ffmpeg"
    script.write_text('#!/bin/sh\nfor out; do :; done\n' + FAKE_FFMPEG[when]
                      + 'echo "[out#0/mp4 @ 0x5] Error writing trailer of $out: No space left on device" >&2\n'
                        'exit 1\n')
    script.chmod(0o755)
    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", lambda: str(script))
    out = tmp_path / "out"
    code = main(["run", "paper", "--steps", "30", "--out", str(out), *FAST])
    stdout, stderr = capsys.readouterr()
    lines = stderr.strip().splitlines()
    assert code == 1 and len(lines) == 1, stderr
    assert f"{out / 'video.mp4'}: ffmpeg failed: Error writing trailer of {out / 'video.mp4'}: No space" in lines[0]
    assert not (out / "video.mp4").exists() and temporaries(out) == []
    assert json.loads((out / "run.json").read_text())["status"] == "failed"
    kept = len(list((out / "frames").glob("frame_*.png")))  # whole frames are kept; midway, the run stops early
    assert kept == 31 if when == "at the end" else 0 < kept < 31  # frame 0 is the start, then one a step
    whole_files(out)


@pytest.fixture
def small_disk(tmp_path):
    """A real 300 kB tmpfs, where the machine lets us mount one (root in a container that allows it)."""
    mount = tmp_path / "small"
    mount.mkdir()
    if shutil.which("mount") is None or subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=300k", "tmpfs", str(mount)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here")
    yield mount
    subprocess.run(["umount", str(mount)], check=False)


@pytest.mark.parametrize("settings", [[], ["--set", "output.frames=false", "--set", "render.width=600",
                                          "--set", "render.height=600"]], ids=["frames", "video-only"])
def test_a_real_full_disk(settings, small_disk):
    out = small_disk / "run"
    proc = subprocess.run([sys.executable, "-m", "tifluid", "run", "paper", "--steps", "300", "--out", str(out),
                           "--quiet", *settings], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1 and proc.stdout == "", proc.stderr
    assert proc.stderr.count("\n") == 1 and "No space left on device" in proc.stderr
    assert f"{out}/" in proc.stderr and "Traceback" not in proc.stderr
    assert temporaries(out) == []
    whole_files(out)
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "failed" and "No space left on device" in record["message"]


# ---------------------------------------------------------------------------------------------
# Stale temporaries
# ---------------------------------------------------------------------------------------------

STALE = [".video.4242-3.tmp.mp4", ".run.4242-0.tmp.json", "frames/.frame_00001.4242-7.tmp.png", "member/.final.1-2.tmp.ply"]
KEPT = [".keep", "notes.tmp.txt", "frames/.frame.tmp", ".video.tmp.mp4"]  # not names tifluid gives


def test_remove_stale_temps_removes_only_tifluids(tmp_path):
    for name in STALE + KEPT:
        (tmp_path / name).parent.mkdir(exist_ok=True)
        (tmp_path / name).write_text("x")
    removed = fileio.remove_stale_temps(tmp_path)
    assert sorted(str(p.relative_to(tmp_path)) for p in removed) == sorted(STALE)
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file()) == sorted(KEPT)


@pytest.mark.parametrize("flag", ["--overwrite", "--resume"])
def test_overwrite_and_resume_remove_what_a_killed_run_left(flag, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["run", "paper", "--out", str(out), "--set", "run.checkpoint_every=5", *FAST]
    assert main([*args, "--steps", "10"]) == 0
    (out / "checkpoint.npz").write_bytes(b"")  # only for --resume to find one: steps already done
    for name in STALE[:3]:
        (out / name).write_text("left by SIGKILL")
    code = main([*args, "--steps", "12", flag])
    assert code == (0 if flag == "--overwrite" else 2)  # --resume: another preset (12 steps), refused after the clean-up
    assert temporaries(out) == []


# ---------------------------------------------------------------------------------------------
# One run per folder
# ---------------------------------------------------------------------------------------------

HOLD = ("import sys; from tifluid.io import files as fileio\n"
        "with fileio.lock_folder(sys.argv[1]):\n    print('locked', flush=True); sys.stdin.read()\n")


@pytest.fixture
def held(tmp_path):
    """Another process holding the lock on tmp_path/out; yields (folder, its pid)."""
    folder = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(folder)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "locked"
    yield folder, proc.pid
    proc.communicate("", timeout=30)
    assert proc.returncode == 0


def test_a_busy_folder_is_refused_naming_the_holder(held, capsys):
    folder, pid = held
    with pytest.raises(BadInput, match=rf"{folder}: busy: another tifluid run \(pid {pid}\)"):
        with fileio.lock_folder(folder):
            pass
    for command in (["run", "paper"], ["report", "paper"]):
        assert main([*command, "--out", str(folder), "--quiet"]) == 2
        _, err = capsys.readouterr()
        assert err.strip() == f"tifluid: error: {folder}: busy: another tifluid run (pid {pid}) is writing here"
    assert sorted(p.name for p in folder.iterdir()) == [".lock"]  # nothing of ours written


def test_the_lock_is_free_again_after_release(tmp_path):
    folder = tmp_path / "f"
    with fileio.lock_folder(folder):
        assert (folder / ".lock").read_text().strip() == str(os.getpid())
        with pytest.raises(BadInput, match="busy"):  # a second holder in the same process too
            with fileio.lock_folder(folder):
                pass
    assert not folder.exists()  # it made the folder, which stayed empty
    folder.mkdir()
    (folder / ".lock").write_text("999999\n")  # left by a killed run: no flock on it, so not busy
    with fileio.lock_folder(folder):
        assert (folder / ".lock").read_text().strip() == str(os.getpid())
    assert list(folder.iterdir()) == []
    with pytest.raises(BadInput, match="not a folder"):
        (tmp_path / "file").write_text("x")
        with fileio.lock_folder(tmp_path / "file"):
            pass


def test_two_runs_into_one_folder(tmp_path):
    out = tmp_path / "out"
    first = subprocess.Popen([sys.executable, "-m", "tifluid", "run", "paper", "--out", str(out), *LONG,
                              "--set", "run.checkpoint_every=500"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    deadline = time.time() + 120
    while not (out / "checkpoint.npz").exists() and time.time() < deadline:  # it is stepping
        time.sleep(0.05)
    second = subprocess.run([sys.executable, "-m", "tifluid", "run", "paper", "--out", str(out), "--overwrite",
                             "--quiet"], capture_output=True, text=True, timeout=120)
    first.send_signal(signal.SIGINT)
    _, err = first.communicate(timeout=120)
    assert second.returncode == 2, second.stderr
    assert second.stderr == f"tifluid: error: {out}: busy: another tifluid run (pid {first.pid}) is writing here\n"
    assert first.returncode == 130 and err.count("\n") == 1, err
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"


# ---------------------------------------------------------------------------------------------
# Signals at start-up: exit 130 and one line, whenever they come
# ---------------------------------------------------------------------------------------------

# Without the start-up handlers, a sweep of SIGINT from 0.1 s to 1.85 s (36 launches) gave one
# KeyboardInterrupt traceback and one ignored signal (the run went on); SIGTERM killed with -15.
def _handlers_installed(pid: int, timeout: float = 30.0) -> None:
    """Wait until tifluid's main has installed its handlers: the process catches SIGTERM (Python
    itself only catches SIGINT). Before that, Python is still starting (site, encodings) and a
    signal gets Python's default behaviour, which no program can change."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        status = Path(f"/proc/{pid}/status").read_text()
        caught = int(next(l.split()[1] for l in status.splitlines() if l.startswith("SigCgt:")), 16)
        if caught >> (signal.SIGTERM - 1) & 1:
            return
        time.sleep(0.002)


@pytest.mark.parametrize("signum, after", [(signal.SIGINT, t) for t in (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.5, 0.7, 1.1)]
                         + [(signal.SIGTERM, t) for t in (0.0, 0.1, 0.7)],
                         ids=lambda x: getattr(x, "name", str(x)))
def test_a_signal_during_start_up(signum, after, tmp_path):
    """`after` counts from main's first line: the imports of Taichi, numpy and trimesh follow."""
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "tifluid", "run", "paper", "--out", str(out), *LONG],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _handlers_installed(proc.pid)
    time.sleep(after)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.count("\n") == 1 and err.startswith("tifluid: interrupted") and "Traceback" not in err, err
