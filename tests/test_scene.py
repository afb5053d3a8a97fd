"""Scenes of several droplets: topology, state, per-droplet metrics, the paper's model on two drops."""
import csv
import json

import numpy as np
import pytest

from tifluid.geometry import meshes
from tifluid.config import presets
from tifluid.app.cli import main
from tifluid.sim.driver import Driver
from tifluid.geometry.metrics import shape_metrics
from tifluid.core.state import State
from tifluid.core.topology import Topology

TWO = """
name = "two"
[mesh]
kind = "icosphere"
subdivisions = 2
[forces]
sigma = 0.05
[run]
steps = 30
box = [20.0, 20.0, 20.0]
[[droplets]]
center = [-2.0, 0.0, 0.0]
[[droplets]]
center = [2.0, 0.0, 0.0]
radius = 0.7
[output]
frames = false
video = false
"""


def test_topology_joins_droplets_and_gathers_per_vertex():
    (v1, f1), (v2, f2) = meshes.icosphere(1), meshes.octasphere(1)
    top = Topology.join([(f1, len(v1)), (f2, len(v2))])
    assert top.n_vertices == len(v1) + len(v2) and top.n_droplets == 2
    assert top.droplet.tolist() == [0] * len(v1) + [1] * len(v2)
    assert np.array_equal(top.droplet_mesh(1, np.vstack([v1, v2]))[1], f2)
    offsets, faces, corner = top.vertex_faces
    for i in (0, len(v1) + 3):  # every incident face, once, with the vertex at the stated corner
        found = faces[offsets[i]:offsets[i + 1]]
        assert set(found) == set(np.nonzero((top.faces == i).any(axis=1))[0])
        assert (top.faces[found, corner[offsets[i]:offsets[i + 1]]] == i).all()
    assert len(top.boundary_edges) == 0
    cap = Topology.of(f1[:-3])  # an open mesh: its rim
    assert len(cap.boundary_edges) == 9 and len(cap.boundary_vertices) >= 3


def test_boundary_loops_are_the_walk_along_the_rim_edges():
    """Topology.boundary_loops (gpytoolbox's walk, put in order) against a plain walk of the rim
    edges, each loop from its smallest vertex: a cap, a tube (two rims) and a closed drop, joined;
    a pinched rim is refused."""
    parts = [meshes.tube()[1], meshes.icosphere(1)[1], meshes.spherical_cap(70.0, n_vertices=300)[1]]
    top = Topology.join([(f, int(f.max()) + 1) for f in parts])
    nxt, expected, left = dict(top.boundary_edges.tolist()), [], set(top.boundary_edges[:, 0].tolist())
    while left:
        loop = [min(left)]
        while nxt[loop[-1]] != loop[0]:
            loop.append(nxt[loop[-1]])
        left -= set(loop)
        expected.append(loop)
    assert [loop.tolist() for loop in top.boundary_loops] == expected and len(expected) == 3
    assert all(loop.dtype == np.int64 for loop in top.boundary_loops)
    assert Topology.of(meshes.icosphere(1)[1]).boundary_loops == ()
    bowtie = np.array([[0, 1, 2], [0, 3, 4]])  # two triangles touching at vertex 0
    with pytest.raises(ValueError, match="pinched"):
        Topology.of(bowtie).boundary_loops


def test_state_clone_and_arrays_round_trip():
    s = State(np.random.default_rng(1).normal(size=(10, 3)), phi=np.arange(10.0), step=7, time=0.25)
    c = s.clone()
    c.x[0] = 99
    assert s.x[0, 0] != 99
    back = State.from_arrays(s.arrays())
    assert np.array_equal(back.x, s.x) and np.array_equal(back.phi, s.phi) and back.v is None
    assert (back.step, back.time) == (7, 0.25)


@pytest.fixture(scope="module")
def two_preset(tmp_path_factory):
    path = tmp_path_factory.mktemp("two") / "two.toml"
    path.write_text(TWO)
    return path


def test_two_droplets_step_with_the_paper_model_and_push_apart(two_preset):
    preset = presets.load(two_preset)
    driver = Driver(preset)
    top = driver.scene.topology
    assert top.n_droplets == 2 and top.n_vertices == 2 * 162
    start = driver.state.x.copy()
    rows0 = driver.rows()
    driver.advance(30)
    rows = driver.rows()
    driver.close()
    assert [r["droplet"] for r in rows] == [0, 1]
    for d, (a, b) in enumerate(top.vertex_ranges):  # each row is that droplet's own shape metrics
        own = shape_metrics(driver.state.x[a:b], top.faces[top.face_ranges[d][0]:top.face_ranges[d][1]] - a)
        assert rows[d]["volume"] == pytest.approx(own["volume"], rel=1e-12)
    assert rows0[1]["volume"] == pytest.approx(4 / 3 * np.pi * 0.7**3, rel=1e-9)
    # Repulsion acts between droplets too: their centres move apart along x.
    c0 = [start[a:b].mean(axis=0) for a, b in top.vertex_ranges]
    c1 = [driver.state.x[a:b].mean(axis=0) for a, b in top.vertex_ranges]
    assert (c1[1][0] - c1[0][0]) > (c0[1][0] - c0[0][0]) + 1e-3


def test_a_two_droplet_run_writes_rows_per_droplet_and_one_ply(two_preset, tmp_path):
    import trimesh

    out = tmp_path / "run"
    assert main(["run", str(two_preset), "--out", str(out), "--quiet", "--set", "droplets.1.center=[3,0,0]"]) == 0
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert [(int(r["step"]), int(r["droplet"])) for r in rows[:4]] == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert len(rows) == 2 * 31
    record = json.loads((out / "run.json").read_text())
    assert record["preset"]["droplets"][1]["center"] == [3.0, 0.0, 0.0]
    assert record["mesh"]["droplets"] == 2
    mesh = trimesh.load(out / "final.ply", process=False)
    assert len(mesh.split(only_watertight=True)) == 2


def test_droplet_overrides_are_checked(two_preset, capsys):
    assert main(["run", str(two_preset), "--out", "/nonexistent/x", "--set", "droplets.5.center=[0,0,0]"]) == 2
    assert "index below 2" in capsys.readouterr().err
    assert main(["run", str(two_preset), "--out", "/nonexistent/x", "--set", "droplets.0.centre=[0,0,0]"]) == 2
    assert "did you mean 'center'" in capsys.readouterr().err
