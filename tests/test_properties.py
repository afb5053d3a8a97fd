"""Property-based: whatever a user feeds the preset loader or the mesh loader, the only
exception that comes out is the tool's own BadInput."""
import numpy as np
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tifluid.geometry import meshes
from tifluid.io import mesh_files
from tifluid.config import presets
from tifluid.core.errors import BadInput

toml_scalars = st.one_of(st.booleans(), st.integers(-10**20, 10**20), st.floats(allow_nan=True),
                         st.text(max_size=12))
toml_values = st.one_of(toml_scalars, st.lists(toml_scalars, max_size=4),
                        st.dictionaries(st.text(max_size=6), toml_scalars, max_size=3))
known_keys = [(section, f.name) for section, cls in presets.SECTIONS.items()
              for f in __import__("dataclasses").fields(cls)]


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(known_keys + [("run", "stepz"), ("nope", "x")]), toml_values),
                max_size=5))
def test_preset_values_give_a_preset_or_bad_input(entries):
    data: dict = {}
    for (section, key), value in entries:
        data.setdefault(section, {})[key] = value
    try:
        preset = presets.from_dict(data, source="fuzz.toml")
    except BadInput as exc:
        assert "\n" not in str(exc) and str(exc).startswith("fuzz.toml")
        return
    assert isinstance(preset.run.steps, int)
    presets.from_dict(presets.preset_data(presets.dumps(preset)), source="again.toml")  # dumps reads back


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=200))
def test_arbitrary_toml_text(text):
    try:
        presets.from_dict(presets.preset_data(text), source="t.toml")
    except BadInput:
        pass


def _mesh_bytes(kind: str) -> bytes:
    v, f = meshes.icosphere(1)
    data = trimesh.Trimesh(v, f, process=False).export(file_type=kind)
    return data.encode() if isinstance(data, str) else data


SAMPLES = {kind: _mesh_bytes(kind) for kind in ("obj", "ply", "stl", "off")}


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(sorted(SAMPLES)), cut=st.integers(0, 4000),
       flips=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)), max_size=6))
def test_mutated_mesh_files_load_or_give_bad_input(tmp_path_factory, kind, cut, flips):
    data = bytearray(SAMPLES[kind])
    for pos, byte in flips:
        data[pos % len(data)] = byte
    data = bytes(data[: max(1, len(data) - cut)])
    path = tmp_path_factory.mktemp("m") / f"fuzz.{kind}"
    path.write_bytes(data)
    try:
        v, f = mesh_files.load(path)
    except BadInput as exc:
        assert "\n" not in str(exc) and "fuzz." in str(exc)
        return
    meshes.validate(v, f)  # whatever loads is a valid closed mesh
    assert np.isfinite(v).all() and meshes.signed_volume(v, f) > 0
