"""Hostile inputs, class by class: nesting, files that are not regular files, names that escape,
meshes that pass the old checks. Each ends in exit 2 and one line, nothing written."""
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from tifluid.io import files as fileio
from tifluid.geometry import meshes
from tifluid.io import mesh_files
from tifluid.config import presets
from tifluid.app.cli import main
from tifluid.core.errors import BadInput

CORPUS = Path(__file__).parent / "bad_inputs"
FAST = "[run]\nsteps = 2\n[output]\nframes = false\nvideo = false\n"


def one_line_exit_2(capsys, *args, expect=None):
    code = main([*args, "--quiet"] if args[0] in ("run", "report") else list(args))
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, err
    assert out == "" and len(lines) == 1 and lines[0].startswith("tifluid: error: "), err
    if expect:
        assert expect in lines[0], lines[0]
    return lines[0]


# ---------------------------------------------------------------------------------------------
# Parser limits
# ---------------------------------------------------------------------------------------------

NESTINGS = {f"{kind}-{depth}": open_ * depth + inner + close * depth
            for depth in (17, 500, 5000)
            for kind, open_, inner, close in (("array", "[", "", "]"), ("table", "{a=", "1", "}"),
                                              ("mixed", "[{a=", "1", "}]"))}


@pytest.mark.parametrize("value", NESTINGS.values(), ids=NESTINGS.keys())
def test_deep_set_values(value, capsys, tmp_path):
    for command in ("run", "report"):
        line = one_line_exit_2(capsys, command, "paper", "--set", f"run.steps={value}",
                               "--out", str(tmp_path / command), expect="--set run.steps")
        assert "nested too deep" in line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("value", NESTINGS.values(), ids=NESTINGS.keys())
def test_deep_preset_files(value, capsys, tmp_path):
    for i, text in enumerate((f"[run]\nbox = {value}\n", f"x = {value}\n", f"{'.'.join(['a'] * len(value))} = 1\n")):
        path = tmp_path / f"deep{i}.toml"
        path.write_text(text)
        for command in ("run", "report"):
            one_line_exit_2(capsys, command, str(path), "--out", str(tmp_path / "out"), expect="nested too deep")
    assert not (tmp_path / "out").exists()


def test_the_deepest_real_presets_still_load():
    for path in presets.shipped():
        presets.read_toml(path)
    data = presets.preset_data("[shared.run]\nbox = [1, 2, 3]\n[x.y.z]\na = [[[[[[[[[[[[1]]]]]]]]]]]]\n")
    assert data["x"]["y"]["z"]["a"][0][0][0][0][0][0][0][0][0][0][0] == [1]  # 16 levels: the limit


def test_huge_values_stay_one_short_line(capsys, tmp_path):
    path = tmp_path / "big.toml"
    path.write_text(f'name = "{"n" * 200}"\n')
    assert len(one_line_exit_2(capsys, "run", str(path), "--out", str(tmp_path / "o"))) < 300
    line = one_line_exit_2(capsys, "run", "paper", "--set", "run.steps=" + "9" * 5000, "--out", str(tmp_path / "o"))
    assert len(line) < 300 and "[run] steps" in line


# ---------------------------------------------------------------------------------------------
# Files that are not regular files
# ---------------------------------------------------------------------------------------------

@pytest.fixture
def odd_files(tmp_path):
    """Paths that exist but must never be read whole: devices, a FIFO, a folder, an oversized file."""
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    big = tmp_path / "big.toml"
    with open(big, "wb") as f:
        f.truncate(presets.MAX_PRESET_BYTES + 1)  # sparse: nothing written
    return {"dev-zero": Path("/dev/zero"), "dev-urandom": Path("/dev/urandom"), "fifo": fifo,
            "folder": folder, "oversized": big}


@pytest.mark.parametrize("kind", ["dev-zero", "dev-urandom", "fifo", "folder", "oversized"])
def test_preset_paths_that_are_not_regular_files(kind, odd_files, capsys, tmp_path):
    # In-process: a FIFO would block forever and /dev/zero would fill the memory if they were read.
    path = odd_files[kind]
    for command in ("run", "report"):
        one_line_exit_2(capsys, command, str(path), "--out", str(tmp_path / "out"), expect=str(path))
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("kind", ["dev-zero", "fifo", "folder"])
def test_mesh_and_image_paths_that_are_not_regular_files(kind, odd_files, capsys, tmp_path):
    path = odd_files[kind]
    mesh = tmp_path / "mesh.toml"
    mesh.write_text(f'[mesh]\nkind = "file"\npath = "{path}"\n')
    one_line_exit_2(capsys, "run", str(mesh), "--out", str(tmp_path / "out"), expect="[mesh] path")
    image = tmp_path / "image.toml"
    image.write_text(f'[render]\nshading = "glass"\nbackdrop = "image"\nenvironment = "{path}"\n')
    one_line_exit_2(capsys, "run", str(image), "--out", str(tmp_path / "out"), expect="[render] environment")
    with pytest.raises(BadInput, match="mesh"):
        mesh_files.load(path)
    assert not (tmp_path / "out").exists()


def test_an_oversized_mesh_is_refused_before_reading(tmp_path):
    big = tmp_path / "big.stl"
    with open(big, "wb") as f:
        f.truncate(mesh_files.MAX_FILE_BYTES + 1)
    with pytest.raises(BadInput, match="at most"):
        mesh_files.load(big)


def test_a_fifo_preset_does_not_hang_the_console_script(tmp_path):
    fifo = tmp_path / "p.toml"
    os.mkfifo(fifo)
    proc = subprocess.run([sys.executable, "-m", "tifluid", "run", str(fifo), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "not a regular file" in proc.stderr


def test_read_regular_file_reads_a_regular_file(tmp_path):
    path = tmp_path / "x"
    path.write_bytes(b"abc")
    assert fileio.read_regular_file(path, 3, "x") == b"abc"
    with pytest.raises(BadInput, match="at most 2 bytes"):
        fileio.read_regular_file(path, 2, "x")


# ---------------------------------------------------------------------------------------------
# Names that escape
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("stem, name", [("..", "preset"), (".", "preset"), ("...", "preset"), ("-", "preset"),
                                        ("my droplet", "my-droplet"), ("../../etc", "etc"),
                                        (".hidden", "hidden"), ("über", "ber"), ("a" * 100, "a" * 64),
                                        ("--set", "set")])
def test_a_file_stem_becomes_a_safe_folder_name(stem, name):
    assert presets.default_name(f"/some/where/{stem}.toml") == name


def test_a_preset_named_dotdot_by_its_file_stays_in_out(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "run.json").write_text("mine\n")
    (tmp_path / "...toml").write_text(FAST)
    assert main(["run", "...toml", "--quiet"]) == 0
    assert (tmp_path / "run.json").read_text() == "mine\n"  # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["...toml", "out", "run.json"]
    assert (tmp_path / "out" / "preset" / "run.json").is_file()
    assert capsys.readouterr().out.strip() == str(Path("out") / "preset")


def test_an_explicit_name_that_climbs_out_is_bad_input(tmp_path, capsys):
    for name in ("..", ".", "../x", "/tmp/x", "a/b", "", "x" * 65):
        path = tmp_path / "named.toml"
        path.write_text(f"name = {name!r}\n".replace("'", '"') + FAST)
        one_line_exit_2(capsys, "run", str(path), expect="name")


# ---------------------------------------------------------------------------------------------
# Meshes that validation let through
# ---------------------------------------------------------------------------------------------

def fans_by_brute_force(faces):
    """Per vertex, how many groups its incident faces form when faces sharing an edge at it are joined."""
    counts = {}
    for v in np.unique(faces):
        around = [tuple(f) for f in faces if v in f]
        group = {f: i for i, f in enumerate(around)}
        changed = True
        while changed:
            changed = False
            for f in around:
                for g in around:
                    if len((set(f) & set(g)) - {v}) == 1 and group[f] != group[g]:
                        low = min(group[f], group[g])
                        group[f] = group[g] = low
                        changed = True
        counts[int(v)] = len(set(group.values()))
    return counts


def bow_tie():
    """Two octaspheres touching at one vertex: the second's vertex 1 (-1, 0, 0) is the first's 0 (1, 0, 0)."""
    v, f = meshes.octasphere(1)
    n = len(v)
    keep = np.array([i for i in range(n) if i != 1])
    index = np.empty(n, int)
    index[keep] = n + np.arange(len(keep))
    index[1] = 0
    return np.vstack([v, v[keep] + [2, 0, 0]]), np.vstack([f, index[f]])


def pinched():
    """One octasphere with its two poles (no common neighbour at level 2) made one vertex."""
    v, f = meshes.octasphere(2)
    top, bottom = int(np.argmax(v[:, 2])), int(np.argmin(v[:, 2]))
    v = v.copy()
    v[[top, bottom], 2] = 0.0  # both at the centre: a sphere squeezed shut at its axis
    f = np.where(f == bottom, top, f)
    f = np.where(f > bottom, f - 1, f)
    return np.delete(v, bottom, axis=0), f


@pytest.mark.parametrize("make, pinch", [(bow_tie, 0), (pinched, None)])
def test_non_manifold_vertices_match_brute_force(make, pinch):
    v, f = make()
    expected = [k for k, c in fans_by_brute_force(f).items() if c > 1]
    assert len(expected) == 1 and (pinch is None or expected == [pinch])
    assert meshes.non_manifold_vertices(f).tolist() == expected
    with pytest.raises(BadInput, match=f"non-manifold vertex {expected[0]}"):
        meshes.validate(v, f, source="m")


def test_manifold_meshes_have_no_pinched_vertex():
    for v, f in (meshes.octasphere(2), meshes.icosphere(1), meshes.uv_sphere(5, 7), meshes.box(1)):
        assert set(fans_by_brute_force(f).values()) == {1}
        assert len(meshes.non_manifold_vertices(f)) == 0


def obj_text(v, f):
    return ("".join(f"v {a!r} {b!r} {c!r}\n" for a, b, c in np.asarray(v, float).tolist())
            + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in np.asarray(f).tolist()))


def hostile_meshes():
    v, f = meshes.octasphere(1)
    stl = "solid s\n" + "".join(
        "facet normal 0 0 0\nouter loop\n" + "".join(f"vertex {x!r} {y!r} {z!r}\n" for x, y, z in v[t].tolist())
        + "endloop\nendfacet\n" for t in f) + "endsolid s\n"
    return {
        "bow_tie.obj": obj_text(*bow_tie()), "pinched.obj": obj_text(*pinched()),
        "inf.stl": stl.replace("vertex 1.0 0.0 0.0", "vertex 1e400 0 0", 1),
        "nan.stl": stl.replace("vertex 1.0 0.0 0.0", "vertex nan 0 0", 1),
        "inf.obj": obj_text(v, f).replace("v 1.0", "v 1e400", 1),
        "huge.obj": obj_text(v * 1e300, f), "tiny.obj": obj_text(v * 1e-300, f),
        "index_beyond.obj": obj_text(v, f).replace("f 1 ", "f 99 ", 1),
        "index_negative.obj": obj_text(v, f).replace("f 1 ", "f -99 ", 1),
        "lying.ply": "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\nproperty double x\n"
                     "property double y\nproperty double z\nend_header\n" + "\0" * 64,
    }


@pytest.mark.parametrize("name", hostile_meshes())
def test_hostile_meshes_are_one_bad_input_and_no_warning(name, tmp_path, capsys):
    path = tmp_path / name
    path.write_text(hostile_meshes()[name])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(BadInput) as info:
            mesh_files.load(path)
    assert caught == [] and capsys.readouterr().err == ""   # no numpy warning, no trimesh log line
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    if name in ("bow_tie.obj", "pinched.obj"):
        assert "non-manifold vertex" in str(info.value)


def test_the_console_script_prints_only_the_error_for_an_infinite_coordinate(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "tifluid", "run", str(CORPUS / "mesh_file_inf_coordinate.toml"),
                           "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("tifluid: error: "), proc.stderr


def test_the_surface_tension_model_refuses_a_mesh_too_large_to_factorise_quickly(tmp_path, capsys):
    from tifluid.app.cli import main

    out = tmp_path / "big"
    code = main(["run", "tension-paper", "--out", str(out), "--quiet", "--set", "mesh.level=7"])  # 65538 vertices
    err = capsys.readouterr().err
    assert code == 2 and "at most 20000 vertices" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
