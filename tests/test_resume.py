"""An interrupted run, resumed, ends with the same files as an uninterrupted one, byte for byte,
for every model family: the checkpoint keeps every number a step depends on (the State, the
integrator's held numbers, the driver's event state). Each case runs the preset whole, then
again interrupted by a real SIGINT at a chosen step (sent by the run to itself, so there is no
race with the run's end), then --resume; small meshes and frames keep each one fast."""
import json
import os
import signal

import numpy as np
import pytest

from tifluid.app.cli import main
from tifluid.sim.driver import Driver

from test_run import files

SMALL = ["render.width=64", "render.height=64", "output.video=false"]
# the test_pinch dumbbell (one wavelength, its ripple reversed, γ = ρ = R = 1), cut a little sooner:
# it pinches at step 42, the run ends at step 58, after a refinement
PINCH = ["mesh.radius=1.0", "mesh.around=12", "mesh.length=9.0146", "mesh.amplitude=-0.5", "fluid.surface_tension=1.0",
         "fluid.density=1.0", "forces.split_radius=0.8", "forces.neck_edges=10", "run.duration=0.84", "output.speed=5"]
CASES = {  # preset, the step to interrupt after, overrides, the events the run must have made
    "paper": ("paper", 37, ["run.steps=60"], []),
    "tension": ("tension-cube", 4, ["output.frame_every=2"], []),       # converges at step 11: μ, λ, the count
    "walls": ("hydrophilic", 6, ["mesh.vertices=300"], []),             # the volume origin on the wall
    "liquid": ("wobble", 7, ["mesh.subdivisions=2", "run.duration=0.15"], []),  # momenta, the DtN's lagged LU
    "liquid on a wall": ("sessile-wobble", 7, ["mesh.vertices=150", "run.duration=0.06"], []),  # its mirror image
    "bounce": ("bounce", 60, ["mesh.subdivisions=2", "run.duration=0.0085", "droplets.0.velocity=[0, 0, -0.1]"],   # a touchdown at step 1, wettings at
               ["touchdown", "wetting", "wetting", "wetting", "liftoff", "touchdown"]),  # 2, 3, 15, a lift-off at 92
    "merge": ("merge", 8, ["mesh.subdivisions=2"], ["merge", "remesh", "remesh"]),   # at steps 1, 3 and 14
    "collide": ("collide", 36, ["mesh.subdivisions=2", "run.duration=0.16"],     # liquid: a merge at contact,
                ["merge", "remesh", "remesh"]),                                   # step 30, remeshes at 42 and 48
    "split": ("pinch", 47, PINCH, ["split", "remesh"]),                 # in the split's 20-step hold, parted
}


def interrupted_at(monkeypatch, at: int, argv) -> int:
    """The step the run stopped at: a SIGINT at the end of the first advance that reaches `at`."""
    advance, sent = Driver.advance, []

    def advance_then_signal(self, n=1):
        advance(self, n)
        if self.state.step >= at and not sent:
            sent.append(self.state.step)
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(Driver, "advance", advance_then_signal)
    assert main(argv) == 130
    monkeypatch.setattr(Driver, "advance", advance)
    return sent[0]


@pytest.mark.parametrize("case", CASES)
def test_a_resumed_run_ends_with_the_files_of_an_uninterrupted_one(case, tmp_path, monkeypatch):
    preset, at, sets, events = CASES[case]
    args = [a for s in SMALL + sets for a in ("--set", s)]
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert main(["run", preset, "--out", str(whole), "--quiet", *args]) == 0
    record = json.loads((whole / "run.json").read_text())
    assert [e["kind"] for e in record["events"]] == events and record["step"] > at

    stopped = interrupted_at(monkeypatch, at, ["run", preset, "--out", str(cut), "--quiet", *args])
    assert json.loads((cut / "run.json").read_text())["status"] == "interrupted" and stopped < record["step"]
    assert main(["run", preset, "--out", str(cut), "--quiet", "--resume", *args]) == 0
    assert json.loads((cut / "run.json").read_text())["events"] == record["events"]
    a, b = files(whole), files(cut)
    assert sorted(a) == sorted(b) and {"final.ply", "metrics.csv"} <= set(a) and any(k.startswith("frames") for k in a)
    assert [k for k in a if a[k] != b[k]] == []


HELD_DAMAGE = {  # a checkpoint is untrusted input: the numbers it adds are checked too
    "held of another shape": lambda a: a.update({"state.held.lam": np.zeros(5)}),
    "held not finite": lambda a: a.update({"state.held.mu": np.float64(np.nan)}),
    "held as text": lambda a: a.update({"state.held.mu": np.array("1.0")}),
    "extra not per vertex": lambda a: a.update({"state.extra.q": np.zeros(3)}),
    "event field of another shape": lambda a: a.update({"driver.parted": np.zeros((2, 3), np.int64)}),
    "event step not an integer": lambda a: a.update({"driver.split_from": np.float64(1.5)}),
    "velocities of another shape": lambda a: a.update({"velocities": np.zeros((5, 3))}),
}


@pytest.fixture(scope="module")
def tension_checkpoint(tmp_path_factory):
    out = tmp_path_factory.mktemp("ck") / "cut"
    args = ["run", "tension-cube", "--out", str(out), "--quiet", *[a for s in SMALL for a in ("--set", s)]]
    with pytest.MonkeyPatch.context() as monkeypatch:
        interrupted_at(monkeypatch, 4, args)
    return args, out, dict(np.load(out / "checkpoint.npz"))


@pytest.mark.parametrize("damage", HELD_DAMAGE)
def test_a_damaged_held_number_or_event_field_is_bad_input(tension_checkpoint, damage, capsys):
    args, out, arrays = tension_checkpoint
    assert {"state.held.mu", "state.held.lam", "driver.parted", "velocities"} <= set(arrays)
    damaged = dict(arrays)
    HELD_DAMAGE[damage](damaged)
    np.savez(out / "checkpoint.npz", **damaged)
    capsys.readouterr()
    assert main([*args, "--resume"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "checkpoint.npz" in err and "Traceback" not in err, err


def test_lagged_factors_from_degenerate_positions_are_bad_input(tmp_path, monkeypatch, capsys):
    preset, at, sets, _ = CASES["liquid"]
    args = ["run", preset, "--out", str(tmp_path / "cut"), "--quiet", *[a for s in SMALL + sets for a in ("--set", s)]]
    interrupted_at(monkeypatch, at, args)
    path = tmp_path / "cut" / "checkpoint.npz"
    arrays = dict(np.load(path))
    assert "state.held.dtn.lu_x.0" in arrays and "state.held.energy0" in arrays
    np.savez(path, **arrays | {"state.held.dtn.lu_x.0": np.zeros_like(arrays["state.held.dtn.lu_x.0"])})
    capsys.readouterr()
    assert main([*args, "--resume"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "checkpoint.npz" in err and "lagged LU" in err, err


def test_held_numbers_round_trip_and_a_new_mesh_starts_without_them():
    from tifluid.core.state import State

    s = State(np.zeros((4, 3)), phi=np.arange(4.0), step=3, extra={"q": np.arange(4.0)},
              held={"mu": np.float64(0.25), "lam": np.array([1.0, 2.0])})
    back = State.from_arrays(s.arrays())
    assert back.held_value("mu") == 0.25 and back.held_value("lam", (2,)).tolist() == [1.0, 2.0]
    assert back.held_value("absent", default=7) == 7 and np.array_equal(back.extra["q"], s.extra["q"])
    assert State(s.x, held={"mu": np.array([0.5])}).held_value("mu") == 0.5   # a scalar as one element
    moved = s.remapped(np.zeros((2, 3)), np.array([3, 0]))
    assert moved.extra["q"].tolist() == [3.0, 0.0] and moved.held == {}       # per vertex carried, held not
