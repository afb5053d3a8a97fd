"""The liquid resting on a wall (tifluid.models.liquid.on_wall), against references of its own:
the half-space harmonics' DtN, Rayleigh's period of the free sphere (a free-slip wall at 90° is
a mirror), a Rayleigh–Ritz estimate for a pinned rim computed here, Young's angle, and energy
that potential flow keeps (viscosity only takes it away)."""
import csv
import json

import numpy as np
import pytest
from scipy.special import eval_legendre

from tifluid.app.cli import main
from tifluid.config import presets
from tifluid.core.topology import Topology, closedness_problem
from tifluid.geometry import meshes
from tifluid.io import mesh_files
from tifluid.models.liquid.mirror import Mirror
from tifluid.models.liquid.report import damped_fit
from tifluid.sim.driver import Driver
from tifluid_bench.bench_liquid_walls import ritz_pinned_period

GAMMA, RHO, R = 0.072, 1000.0, 0.02  # the sessile-wobble preset's water and radius
SMALL = ["mesh.vertices=200"]


def rayleigh_l2(radius=R) -> float:
    return 2 * np.pi / np.sqrt(8 * GAMMA / (RHO * radius**3))


def cap_and_mirror(vertices=340):
    x, faces = meshes.spherical_cap(90.0, 2 * np.pi / 3, n_vertices=vertices)
    top = Topology.of(faces, len(x))
    mirror = Mirror(len(x), np.asarray(faces), np.asarray(top.boundary_loops[0]), np.zeros(3), np.array([0.0, 0, 1]))
    return x, mirror


def test_the_mirror_closes_the_cap_into_the_sphere_of_twice_its_volume():
    x, mirror = cap_and_mirror()
    x2, f2 = mirror.mirrored(x), mirror.mirrored_faces
    assert closedness_problem(f2) is None and len(x2) == 2 * len(x) - len(mirror.line)
    assert meshes.signed_volume(x2, f2) == pytest.approx(2 * meshes.signed_volume(x, mirror.faces), rel=1e-12)
    assert np.allclose(x2[mirror.image] * [1, 1, -1], x)


@pytest.mark.parametrize("l, tolerance", [(2, 0.015), (4, 0.04)])
def test_the_mirrored_dtn_is_the_half_space_harmonics(l, tolerance):
    """φ = r^l P_l(cos θ), even about the wall, is harmonic with ∂φ/∂n = 0 on it: q = lφ/R on the cap."""
    from tifluid.kernels import runtime
    from tifluid.kernels.bem import DtN

    runtime.init("cpu")
    x, mirror = cap_and_mirror()
    x2 = mirror.mirrored(x)
    r = np.linalg.norm(x2, axis=1)
    phi = r**l * eval_legendre(l, x2[:, 2] / r)
    q = DtN(Topology.of(mirror.mirrored_faces, len(x2)))(x2, phi)[:mirror.n]
    exact = l * phi[:mirror.n] / r[:mirror.n]
    assert np.linalg.norm(q - exact) / np.linalg.norm(exact) <= tolerance


def heights(sets, duration):
    """(times, cap heights, the line's start and end positions, the driver) of sessile-wobble."""
    d = Driver(presets.load("sessile-wobble", SMALL + sets))
    line = d.integrator.mirror.line
    start, t, h = d.state.x[line].copy(), [], []
    while d.state.time < duration:
        d.advance(1)
        t.append(d.state.time)
        h.append(float(d.state.x[:, 2].max()))
    return np.array(t), np.array(h), start, d.state.x[line], d


def test_a_free_line_at_90_degrees_rings_at_the_free_spheres_rayleigh_period():
    t, h, start, end, d = heights([], 1.2 * rayleigh_l2())
    period = damped_fit(t, h, rayleigh_l2())[0]
    assert abs(period / rayleigh_l2() - 1) <= 0.015
    assert np.abs(end[:, 2]).max() == 0.0 and np.abs(end - start).max() > 1e-4  # on the wall, and moving
    row = d.integrator.metrics(d.state)
    assert abs(row["volume"][0] / (2 * np.pi / 3 * R**3) - 1) <= 1e-9
    assert abs(row["wall0_contact_angle"][0] - 90) <= 2.0 and np.isfinite(row["wall0_normal_velocity"][0])


def test_a_pinned_line_stays_and_rings_faster_at_the_ritz_period():
    reference = ritz_pinned_period()
    assert 0.46 < reference < 0.48  # the issue's "about 0.47 s"
    t, h, start, end, _ = heights(['walls.0.contact_line="pinned"'], 1.3 * reference)
    assert np.abs(end - start).max() <= 1e-12
    period = damped_fit(t, h, reference)[0]
    assert period < rayleigh_l2() and abs(period / reference - 1) <= 0.05


def run(name: str, out, sets) -> int:
    """`tifluid run NAME --out OUT --quiet --set …`: its exit code."""
    return main(["run", name, "--out", str(out), "--quiet", *[a for s in sets for a in ("--set", s)]])


def rows(folder):
    with open(folder / "metrics.csv") as f:
        return list(csv.DictReader(f))


def test_a_hemisphere_on_a_60_degree_wall_spreads_at_youngs_angle_and_loses_energy(tmp_path):
    out = tmp_path / "spread"
    sets = SMALL + ["run.duration=0.25", "output.fps=100", "output.frames=false", "output.video=false"]
    assert run("spread", out, sets) == 0
    found = rows(out)
    t = np.array([float(r["time"]) for r in found])
    angle = np.array([float(r["wall0_contact_angle"]) for r in found])
    base = np.array([float(r["wall0_base_radius"]) for r in found])
    energy = np.array([float(r["energy_total"]) for r in found])
    late = t >= 0.125  # the second half: past the first swings of the capillary wave the release sends out
    assert abs(angle[0] - 90) <= 1.5 and np.all(np.abs(angle[late] - 60) <= 2.5) and abs(angle[late].mean() - 60) <= 1.5
    assert base[-1] > 1.2 * base[0]  # the line has run out (the 60-degree cap: 1.27 times the hemisphere's base)
    # viscosity takes energy away: lower in the second half than anywhere in the first, and never more
    # than the model's slack (5% of the energy to shed, symplectic Euler's swing) above the start
    c = 0.5  # cos 60°: the exact cap of the hemisphere's volume, V = πr³(2 − 3c + c³)/3
    r = (2 * R**3 / (2 - 3 * c + c**3)) ** (1 / 3)
    rest = GAMMA * (2 * np.pi * r**2 * (1 - c) - c * np.pi * r**2 * (1 - c * c))
    assert np.all(energy <= energy[0] + 0.05 * (energy[0] - rest)) and energy[late].max() < energy[~late].min()


@pytest.mark.parametrize("sets, words", [
    (['walls.0.contact_line="sticky"'], "contact_line: expected one of"),
    (['walls.0.contact_line="pinned"', 'forces.model="surface-tension"'], "contact_line: the surface-tension model"),
    (['walls.0.contact_line="pinned"', "walls.0.line_friction=0.1"], "line_friction: a pinned line does not move"),
])
def test_bad_contact_lines_are_one_line(sets, words, tmp_path, capsys):
    out = tmp_path / "bad"
    assert run("sessile-wobble", out, sets) == 2
    err = capsys.readouterr().err
    assert words in err and len(err.strip().splitlines()) == 1 and not out.exists()


def test_a_drop_spreading_thin_without_remeshing_stops_with_a_status_not_a_traceback(tmp_path, capsys):
    """Without remeshing, the 30-degree spread's stretched triangles end the run as diverged, in one
    line; on its way it grows thin near the line, and a drop resting on a wall is never looked at for
    necks (it is open: the neck finder's solid would refuse it, and the run would end "failed")."""
    out = tmp_path / "thin"
    sets = SMALL + ["walls.0.contact_angle=30", "run.duration=0.6", "output.frames=false", "output.video=false"]
    assert run("spread", out, sets) == 3
    assert json.loads((out / "run.json").read_text())["status"] == "diverged"
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_a_drop_spreading_on_a_30_degree_wall_is_remeshed_with_its_line_and_volume(tmp_path):
    """A remesh keeps the line on the wall and the volume."""
    out = tmp_path / "thin"
    sets = SMALL + ["walls.0.contact_angle=30", 'forces.upkeep="remesh"', "run.duration=0.32", "output.fps=100",
                    "output.frames=false", "output.video=false"]
    assert run("spread", out, sets) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "done" and "remesh" in [e["kind"] for e in record["events"]]
    volume = np.array([float(r["volume"]) for r in rows(out)])
    assert np.abs(volume / (2 * np.pi / 3 * R**3) - 1).max() <= 1e-9
    x, faces = mesh_files.load(out / "final.ply", closed=False)
    rim = Topology.of(faces, len(x)).boundary_loops[0]
    assert np.abs(x[rim, 2]).max() <= 1e-12 * R


BOUNCE = ["mesh.subdivisions=2", "output.frames=false", "output.video=false",  # 162 vertices,
          "droplets.0.velocity=[0, 0, -0.1]"]                                    # a gentle landing


def test_a_landing_drop_touches_down_at_the_gap_with_its_volume_and_energy():
    d = Driver(presets.load("bounce", BOUNCE))
    before, faces = None, d.scene.topology.faces  # the closed drop's
    while not d.events:
        before = (d.integrator.metrics(d.state), d.state.x.copy())
        d.advance(1)
    (row, x), event = before, d.events[0]
    assert event["kind"] == "touchdown" and d.scene.topology.boundary_loops
    rim = d.scene.topology.boundary_loops[0]
    assert np.abs(d.state.x[rim, 2]).max() == 0.0 and d.state.x[:, 2].min() >= 0.0
    after = d.integrator.metrics(d.state)
    assert abs(after["volume"][0] / (4 / 3 * np.pi * 1e-9) - 1) <= 1e-9
    edge = meshes.edge_lengths(x, faces).mean()
    patch = np.pi * (1.5 * edge) ** 2  # the wetted patch a landing makes: the scale of what the cut changes
    assert abs(after["energy_total"] - row["energy_total"]) <= 0.1 * GAMMA * patch
    assert after["com_velocity_z"] == pytest.approx(row["com_velocity_z"], rel=0.02)  # still moving in


def test_a_gentle_landing_on_a_repellent_wall_bounces_off_as_one_drop(tmp_path):
    out = tmp_path / "bounce"
    assert run("bounce", out, BOUNCE) == 0
    record = json.loads((out / "run.json").read_text())
    kinds = [e["kind"] for e in record["events"] if e["kind"] in ("touchdown", "liftoff")]
    assert kinds[:2] == ["touchdown", "liftoff"] and kinds[-1] == "liftoff"
    found = rows(out)
    first, last = found[0], found[-1]
    assert float(first["com_velocity_z"]) < 0 < float(last["com_velocity_z"])  # in, then out
    assert abs(float(last["volume"]) / float(first["volume"]) - 1) <= 1e-9
    x, faces = mesh_files.load(out / "final.ply")  # closed: it left the wall
    assert x[:, 2].min() > 0


@pytest.mark.slow
def test_the_bounces_contact_time_is_richard_clanet_and_queres(tmp_path):
    """2.6·√(ρR³/γ) (Nature 417, 811, 2002), within 20%, at the shipped 642 vertices and 0.3 m/s; the
    drop leaves as one closed drop, its volume within 1e-6, at most as fast as it came and with its
    energy (inviscid) within 1%."""
    out = tmp_path / "bounce"
    assert run("bounce", out, ["output.frames=false", "output.video=false"]) == 0
    events = json.loads((out / "run.json").read_text())["events"]
    times = {e["kind"]: e["time"] for e in reversed(events)}
    assert abs((times["liftoff"] - times["touchdown"]) / (2.6 * np.sqrt(RHO * 1e-9 / GAMMA)) - 1) <= 0.2
    first, last = rows(out)[0], rows(out)[-1]
    assert float(first["com_velocity_z"]) == pytest.approx(-0.3, rel=1e-6)
    assert 0 < float(last["com_velocity_z"]) <= -float(first["com_velocity_z"])
    assert abs(float(last["energy_total"]) / float(first["energy_total"]) - 1) <= 0.01
    assert abs(float(last["volume"]) / float(first["volume"]) - 1) <= 1e-6
    x, faces = mesh_files.load(out / "final.ply")  # closed: it left the wall as one drop
    assert x[:, 2].min() > 0 and Topology.of(faces, len(x)).n_droplets == 1


def test_the_report_states_the_bounces_contact_time_against_richard_clanet_and_quere():
    from tifluid.models.liquid import report
    from tifluid.report.runs import simulate

    preset = presets.load("bounce", BOUNCE + ["run.duration=0.0085"])
    run = simulate(preset)
    found = report.liquid(run, preset, ("energy.png", "modes.png"))
    kinds = {e["kind"]: e["time"] for e in reversed(run.events)}
    assert found["contact_time"] == pytest.approx(kinds["liftoff"] - kinds["touchdown"], rel=1e-12)
    assert found["contact_time_reference"] == pytest.approx(2.6 * np.sqrt(RHO * 1e-9 / GAMMA), rel=1e-6)
    assert any("Richard, Clanet & Quéré" in line for line in found["section"]["lines"])


def test_a_line_with_friction_moves_at_the_molecular_kinetic_speed_and_spends_the_energy_it_frees():
    """One implicit step of line.frictional_line on a 90° cap against Young's 30°: a stiff friction
    moves the line at v = (γ/ζ)(cos 30° − cos 90°), and the surface energy falls by the friction's
    ζv²·dt per length (the proximal step's linear regime); a weak one is cut at MOVE of an edge
    and still only takes energy; the volume it sweeps is taken back next to it."""
    from tifluid.geometry import contact
    from tifluid.kernels import runtime, surface
    from tifluid.models.liquid import line as friction_line

    runtime.init("cpu")
    x, mirror = cap_and_mirror()
    x2 = mirror.mirrored(x)
    top = Topology.of(mirror.mirrored_faces, len(x2))
    cos = np.cos(np.radians(30.0))

    def gradients(y):
        ga, gv = surface.gradients(y, top)
        ga[mirror.line] -= 2 * cos * contact.wetted_area_gradient(y[mirror.line], mirror.normal)
        return ga, gv

    def energy_volume(y):  # over γ, the mirrored drop's
        a, v = surface.areas_volumes(y, top)
        return a.sum() - 2 * cos * contact.wetted_area(y[mirror.line], mirror.normal), v.sum()

    (e0, v0), dt = energy_volume(x2), 1e-3
    for zeta in (1e3, 1.0, 1e-3):
        y = friction_line.frictional_line(x2, mirror, gradients, zeta, GAMMA, dt)
        move = y[mirror.line] - x2[mirror.line]
        outward = np.einsum("ij,ij->i", move, x2[mirror.line]) / np.linalg.norm(x2[mirror.line], axis=1)
        assert np.all(outward > 0) and np.abs(move[:, 2]).max() == 0.0  # out along the wall
        e1, v1 = energy_volume(y)
        spent = 2 * zeta * np.sum(friction_line.line_lengths(x2, mirror.line) * outward**2) / (GAMMA * dt)
        assert e1 - e0 <= -0.5 * spent < 0  # the proximal step's bound: the energy pays the friction
        assert np.max(outward / friction_line.line_reach(x2, mirror)) <= 1 + 1e-9
        if zeta >= 1.0:
            assert outward.mean() / (dt * GAMMA / zeta * cos) == pytest.approx(1, abs=0.01)
            assert e1 - e0 == pytest.approx(-spent, rel=1e-3) and abs(v1 / v0 - 1) <= 1e-9


STICK = ["mesh.subdivisions=2", "output.frames=false", "output.video=false"]  # the stick preset at 162 vertices


def test_a_drop_landing_on_a_30_degree_wall_with_line_friction_spreads_and_stays():
    """Without friction the line a touchdown leaves (near 180° against Young's 30°) makes energy in
    its first step on the wall (the issue's 642 vertices: Diverged); with it the coarse drop spreads,
    stays on the wall, keeps its volume, and its energy falls: in every step between remeshes and
    wettings (to 1e-6 of its touchdown value, for roundoff); through them (each re-discretises the
    surface, the coarse mesh's first wetting the most) it rises 5% of it at most, and the ceiling
    takes 1% of it at most."""
    d = Driver(presets.load("stick", STICK))
    while not d.scene.topology.boundary_loops:
        d.advance(1)
    first = d.integrator.metrics(d.state)
    energy, rises, start = [first["energy_total"]], [], d.state.step
    while d.state.step < start + 80:
        events = len(d.events)
        d.advance(1)
        row = d.integrator.metrics(d.state)
        assert d.scene.topology.boundary_loops, "it left the wall"
        assert abs(row["volume"][0] / (4 / 3 * np.pi * 1e-9) - 1) <= 1e-9
        if len(d.events) == events:  # a step of the flow and the line alone
            rises.append(row["energy_total"] - energy[-1])
        energy.append(row["energy_total"])
    assert "liftoff" not in [e["kind"] for e in d.events] and row["energy_removed"] <= 0.01 * energy[0]
    assert max(rises) <= 1e-6 * energy[0] and max(energy) <= 1.05 * energy[0] and energy[-1] < 0.6 * energy[0]
    assert row["wall0_base_radius"][0] > 2 * first["wall0_base_radius"][0]


@pytest.mark.slow
def test_the_issues_stick_case_lands_spreads_and_settles_to_the_30_degree_cap(tmp_path):
    """The issue's `stick` (the shipped preset): the 1 mm drop at 0.3 m/s onto a 30° wall, ν = 2e-5,
    with line friction 0.1 Pa·s, at 642 vertices: no liftoff in 50 ms, the cap height at the end
    within 1% of the exact 30° cap of its volume, the volume within 1e-9 at every row, and the total
    energy (viscous: it falls) never more above its first row on the wall, nor above its lowest so
    far, than 1.5% of that (the first violent millisecond's remeshes and wettings, each of which
    re-discretises the surface), and 1e-3 once the drop has recoiled (from 20 ms)."""
    out = tmp_path / "stick"
    assert run("stick", out, ["output.frames=false", "output.video=false", "output.metrics_every=5"]) == 0
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "done" and "liftoff" not in [e["kind"] for e in record["events"]]
    found = [r for r in rows(out) if r["wall0_cap_height"] not in ("", "nan")]
    volume = 4 / 3 * np.pi * 1e-9
    assert np.abs(np.array([float(r["volume"]) for r in found]) / volume - 1).max() <= 1e-9
    energy, t = (np.array([float(r[k]) for r in found]) for k in ("energy_total", "time"))
    rise = energy - np.minimum.accumulate(energy)
    assert energy.max() <= 1.015 * energy[0] and rise.max() <= 0.015 * energy[0]
    assert rise[t > 0.02].max() <= 1e-3 * energy[0]
    exact = meshes.cap_radius(30.0, volume) * (1 - np.cos(np.radians(30.0)))
    assert float(found[-1]["wall0_cap_height"]) == pytest.approx(exact, rel=0.01)
