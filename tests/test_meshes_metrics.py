import numpy as np
import pytest
import trimesh

from tifluid.geometry import meshes
from tifluid.io import mesh_files
from tifluid.core.errors import BadInput
from tifluid.geometry.metrics import shape_metrics

GENERATED = {
    "octasphere": lambda: meshes.octasphere(3),
    "icosphere": lambda: meshes.icosphere(2),
    "uv_sphere": lambda: meshes.uv_sphere(16, 16),
    "box": lambda: meshes.box(2),
    "ellipsoid": lambda: meshes.ellipsoid(1, 1, 2, 2),
}


def test_paper_counts():
    for v, f in (meshes.octasphere(3), meshes.uv_sphere(16, 16)):
        assert (len(v), len(f)) == (258, 512)


@pytest.mark.parametrize("name", GENERATED)
def test_generated_meshes_are_closed_and_outward(name):
    v, f = GENERATED[name]()
    assert v.dtype == np.float64 and f.dtype == np.int32 and v.shape[1] == 3 and f.shape[1] == 3
    meshes.validate(v, f, name)
    m = trimesh.Trimesh(v, f, process=False)
    assert m.is_watertight and m.is_winding_consistent and m.volume > 0
    assert shape_metrics(v, f)["inverted_faces"] == 0


def test_metrics_of_known_shapes():
    v, f = meshes.ellipsoid(1, 1, 2, 4)
    m = shape_metrics(v, f)
    assert m["pole_ratio"] == pytest.approx(2.0, rel=1e-9)  # solid moments of an ellipsoid: c/a exactly
    assert m["axis_ratio"] == pytest.approx(2.0, rel=1e-9)
    assert m["volume"] == pytest.approx(trimesh.Trimesh(v, f).volume, rel=1e-12)
    # a UV sphere's vertices crowd at the poles, but the solid is round
    s = shape_metrics(*meshes.uv_sphere(64, 64))
    assert s["axis_ratio"] < 1.002 and s["sphericity"] > 0.999 and s["radius_deviation"] < 1e-12
    moved = shape_metrics(v + [0, 0, 0.25], f, previous=v)
    assert moved["max_displacement"] == pytest.approx(0.25)
    flipped = shape_metrics(v, f[:, ::-1])
    assert flipped["inverted_faces"] == len(f)


def write(tmp_path, name, v, f):
    path = tmp_path / name
    trimesh.Trimesh(v, f, process=False).export(path)
    return path


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".off", ".glb"])
def test_load_round_trips_formats(tmp_path, suffix):
    v, f = meshes.icosphere(1)
    lv, lf = mesh_files.load(write(tmp_path, "m" + suffix, v, f))
    assert len(lv) == len(v) and len(lf) == len(f)
    assert trimesh.Trimesh(lv, lf).volume == pytest.approx(trimesh.Trimesh(v, f).volume, rel=1e-5)


def test_load_turns_an_inside_out_mesh_round(tmp_path):
    v, f = meshes.icosphere(1)
    lv, lf = mesh_files.load(write(tmp_path, "inside_out.ply", v, f[:, ::-1]))
    assert meshes.signed_volume(lv, lf) > 0


def bad_meshes():
    v, f = meshes.icosphere(1)
    two = (np.vstack([v, v + 5]), np.vstack([f, f + len(v)]))
    wound = f.copy()
    wound[0] = wound[0, ::-1]
    degenerate_v = v.copy()
    degenerate_v[f[0, 1]] = degenerate_v[f[0, 0]]
    nan_v = v.copy()
    nan_v[3, 1] = np.nan
    return {
        "open": ((v, f[1:]), "watertight"),
        "wound": ((v, wound), "wound"),
        "degenerate": ((degenerate_v, f), "degenerate"),
        "nonfinite": ((nan_v, f), "non-finite"),
        "two_components": (two, "components"),
    }


@pytest.mark.parametrize("case", list(bad_meshes()))
def test_validate_rejects(case):
    (v, f), words = bad_meshes()[case]
    with pytest.raises(BadInput, match=words):
        meshes.validate(v, f, "m.ply")


def test_load_rejects_files_that_are_not_meshes(tmp_path):
    empty = tmp_path / "empty.ply"
    empty.write_bytes(b"")
    junk = tmp_path / "junk.obj"
    junk.write_text("this is not a mesh\n")
    for path in (empty, junk, tmp_path / "missing.stl"):
        with pytest.raises(BadInput, match=path.name):
            mesh_files.load(path)
