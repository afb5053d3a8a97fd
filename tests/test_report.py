"""`tifluid report`: the default comparison runs, its HTML carries report.json's numbers and
embeds every image, the verdicts follow the numbers (checked against trimesh's mass properties
and numpy on final.ply), Surface Evolver (when installed) rounds the spring model's deformed
shapes again, one camera frames every member, and a real headless browser shows the page alone."""
import base64
import json
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
import trimesh

from tifluid.io import evolver
from tifluid.geometry import meshes
from tifluid.report import compose as report
from tifluid.core.errors import BadInput

STEPS = 60


class Page(HTMLParser):
    """Tables by id (rows of cell texts; a colspan cell repeated) and every <img src>."""

    def __init__(self):
        super().__init__()
        self.tables, self.images = {}, []
        self._table = self._row = self._cell = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self._table = self.tables.setdefault(a.get("id"), [])
        elif tag == "tr" and self._table is not None:
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell, self._span = [], int(a.get("colspan", 1))
        elif tag == "img":
            self.images.append(a["src"])

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row += ["".join(self._cell).strip()] * self._span
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self._table.append(self._row)
            self._row = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def parse(path: Path) -> Page:
    page = Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


@pytest.fixture(scope="module")
def default_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    html_path = report.make_report([], out, overrides=[f"run.steps={STEPS}"], progress=False)
    return html_path, json.loads((out / "report.json").read_text())


def by_name(data):
    return {m["name"]: m for m in data["members"]}


def test_default_report_runs_the_four_meshes(default_report):
    html_path, data = default_report
    assert html_path.name == "report.html" and html_path.is_file()
    assert (html_path.parent / "report.md").is_file()
    assert [m["name"] for m in data["members"]] == ["paper", "icosphere", "football", "football-fixed"]
    members = by_name(data)
    assert members["paper"]["vertices"] == 258 and members["football"]["vertices"] == 258
    assert members["icosphere"]["vertices"] == 642
    for m in data["members"]:
        assert m["status"] == "done" and m["steps"] == STEPS
        assert [row["label"] for row in m["table"]] == [0, STEPS]  # checkpoint 100 is past the end
        assert m["series"]["step"] == list(range(STEPS + 1))
        assert m["table"][0]["volume_ratio"] == 1.0
        assert (html_path.parent / m["files"]["metrics"]).is_file()


def test_html_tables_carry_the_json_numbers(default_report):
    html_path, data = default_report
    page = parse(html_path)
    metric_cells = [row for row in page.tables["metrics"] if not row[0] == "mesh"]
    expected, md_rows = [], []
    for m in data["members"]:
        for row in m["table"]:
            expected.append([m["name"], str(row["label"])] + [report.fmt(row[k]) for k, _ in report.TABLE])
            md_rows.append(expected[-1])
        t = m["tension"]
        if t["table"]:
            expected.append([m["name"], "surface tension"] + [report.fmt(t["table"][k]) for k, _ in report.TABLE])
            md_rows.append(expected[-1])
        e = m["evolver"]
        if e["table"]:
            expected.append([m["name"], "Surface Evolver"] + [report.fmt(e["table"][k]) for k, _ in report.TABLE])
            md_rows.append(expected[-1])
        else:  # one note across the metric columns
            expected.append([m["name"], "Surface Evolver"] + [e["text"]] * len(report.TABLE))
            md_rows.append([m["name"], "Surface Evolver", e["text"]] + [""] * (len(report.TABLE) - 1))
    assert metric_cells == expected
    # the numbers themselves, not only their text: the final row is the last step of the series
    for m in data["members"]:
        final = m["table"][-1]
        assert final["pole_ratio"] == m["series"]["pole_ratio"][-1]
        assert final["volume_ratio"] == pytest.approx(m["series"]["volume"][-1] / m["series"]["volume"][0])
    summary = [row for row in page.tables["summary"] if row[0] != "mesh"]
    def seconds(t):
        return "—" if t is None else f"{t:.2f}"
    assert summary == [[m["name"], str(m["vertices"]), str(m["steps"]), m["verdict"]["text"], m["tension"]["text"],
                        m["evolver"]["text"], " / ".join(seconds(m["times"][k]) for k in ("run_s", "tension_s", "evolver_s"))]
                       for m in data["members"]]
    md = (html_path.parent / "report.md").read_text().splitlines()
    for row in md_rows:
        assert "| " + " | ".join(row) + " |" in md


def images_per_member():
    return 5 if evolver.available() else 4  # first, final, surface tension, (Surface Evolver,) contact sheet


def test_every_image_is_embedded_and_also_written_for_the_markdown(default_report):
    html_path, data = default_report
    page = parse(html_path)
    folder = html_path.parent
    assert len(page.images) == len(report.PLOTS) + images_per_member() * len(data["members"])
    referenced = set(data["plots"].values()) | {m["images"][k] for m in data["members"]
                                                for k in ("first", "final", "sheet", "evolver", "tension") if k in m["images"]}
    assert len(referenced) == len(page.images)
    written = {folder / path: (folder / path).read_bytes() for path in referenced}
    for src in page.images:
        assert src.startswith("data:image/png;base64,")  # the page needs no file beside it
        png = base64.b64decode(src.split(",", 1)[1])
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and png in written.values()
        image = iio.imread(png)
        assert image.ndim == 3 and image.shape[2] in (3, 4) and image.std() > 5  # not blank
    md = (folder / "report.md").read_text()
    assert all(f"]({path})" in md for path in referenced)
    first = iio.imread(folder / data["members"][0]["images"]["first"])
    sheet = iio.imread(folder / data["members"][0]["images"]["sheet"])
    assert sheet.shape[0] > first.shape[0] and sheet.shape[1] > 3 * first.shape[1]  # 2 rows of 4
    assert not any(p.name.startswith(".") for p in folder.rglob("*"))  # no temporary files left


def independent_shape(path):
    """Pole ratio, solid axis ratio and radius deviation of a PLY, from trimesh and numpy alone:
    the second moments S = tr(I)/2 - I from trimesh's inertia tensor about the centre of mass."""
    mesh = trimesh.load(path, process=False)
    inertia = mesh.moment_inertia
    s = np.trace(inertia) / 2 * np.eye(3) - inertia
    eig = np.linalg.eigvalsh(s)
    r = np.linalg.norm(mesh.vertices - mesh.center_mass, axis=1)
    return {"pole_ratio": np.sqrt(s[2, 2] / ((s[0, 0] + s[1, 1]) / 2)), "axis_ratio": np.sqrt(eig[-1] / eig[0]),
            "radius_deviation": r.std() / r.mean()}


def test_verdicts_follow_the_numbers(default_report):
    html_path, data = default_report
    members = by_name(data)
    shapes = {name: independent_shape(html_path.parent / m["files"]["final_mesh"]) for name, m in members.items()}
    for name, m in members.items():
        for key, value in shapes[name].items():
            assert m["table"][-1][key] == pytest.approx(value, rel=1e-6), (name, key)
    # the paper's octasphere: round axes, but visible tips at the six degree-4 vertices
    assert shapes["paper"]["axis_ratio"] < 1.01 and shapes["paper"]["radius_deviation"] > 0.04
    assert members["paper"]["verdict"]["kind"] == "tipped" and "round:" not in members["paper"]["verdict"]["text"]
    assert shapes["football"]["pole_ratio"] >= 1.3
    football = members["football"]["verdict"]
    assert football["kind"] == "prolate" and f"pole ratio {shapes['football']['pole_ratio']:.3f}" in football["text"]
    assert shapes["icosphere"]["radius_deviation"] < 0.02 and shapes["icosphere"]["axis_ratio"] < 1.01
    assert members["icosphere"]["verdict"]["text"].startswith("stays round: sphericity 0.99")
    assert members["football-fixed"]["verdict"]["kind"] == "round"
    assert "Spring model: 2 of 4 meshes round; paper tipped, football prolate." in data["finding"]


def test_the_surface_tension_column_rounds_the_same_meshes(default_report):
    """Each spring-model member's start mesh under model = "surface-tension": its numbers are
    those of its own final.ply (trimesh), it converges round (pole ratio within the issue's 1.005
    on the UV sphere), keeps its volume, and every column's wall time is measured."""
    html_path, data = default_report
    members = by_name(data)
    for name, m in members.items():
        t = m["tension"]
        assert t["status"] == "converged" and 0 < t["steps"] <= data["tension"]["max_steps"]
        mesh_path = html_path.parent / m["files"]["tension_mesh"]
        shape = independent_shape(mesh_path)
        for key, value in shape.items():
            assert t["table"][key] == pytest.approx(value, rel=1e-6), (name, key)
        mesh = trimesh.load(mesh_path, process=False)
        assert mesh.volume == pytest.approx(m["series"]["volume"][0], rel=1e-9)  # the start's, exactly
        sphere = 4 * np.pi * (3 * mesh.volume / (4 * np.pi)) ** (2 / 3)
        assert t["metrics"]["area_excess"] == pytest.approx(mesh.area / sphere - 1, rel=1e-6)
        assert abs(t["metrics"]["volume_drift"]) < 1e-9
        assert t["kind"] == "round" and shape["axis_ratio"] <= 1.005
        times = m["times"]
        assert times["run_s"] > 0 and times["tension_s"] > 0
        assert (times["evolver_s"] is not None) == evolver.available()
    assert members["football"]["tension"]["table"]["pole_ratio"] <= 1.005  # the spring model: >= 1.3
    assert "Surface-tension model on the same meshes: 4 of 4 round." in data["finding"]
    page = parse(html_path)
    assert [r[0] for r in page.tables["summary"][1:]] == list(members)


@pytest.mark.parametrize("values,kind,words", [
    (dict(axis_ratio=1.02, sphericity=0.998, pole_ratio=1.0, radius_deviation=0.01), "round", "round: sphericity 0.9980"),
    (dict(axis_ratio=1.00, sphericity=0.975, pole_ratio=1.0, radius_deviation=0.055), "tipped", "radius deviation 0.055"),
    (dict(axis_ratio=3.5, sphericity=0.82, pole_ratio=3.5, radius_deviation=0.34), "prolate", "pole ratio 3.500"),
    (dict(axis_ratio=1.46, sphericity=0.93, pole_ratio=0.685, radius_deviation=0.2), "oblate", "oblate"),
    (dict(axis_ratio=1.45, sphericity=0.964, pole_ratio=1.02, radius_deviation=0.2), "uneven", "axis ratio 1.450"),
    (dict(axis_ratio=1.01, sphericity=0.96, pole_ratio=1.01, radius_deviation=0.01), "uneven", "uneven"),
    (dict(axis_ratio=1.10, sphericity=0.99, pole_ratio=1.10, radius_deviation=0.05), "prolate", "prolate"),
])
def test_verdict_thresholds(values, kind, words):
    v = report.verdict(values, start=dict(axis_ratio=1.0, sphericity=1.0, pole_ratio=1.0, radius_deviation=0.0))
    assert v["kind"] == kind and words in v["text"]
    assert v["text"].startswith("stays" if kind == "round" else "becomes")
    assert (kind == "round") == ("round:" in v["text"])  # only a round shape is called round


def test_surface_evolver_rounds_the_spring_models_shapes_again(default_report):
    html_path, data = default_report
    members = by_name(data)
    if not evolver.available():
        assert all(m["evolver"]["text"] == report.NOT_INSTALLED for m in data["members"])
        pytest.skip("Surface Evolver (`evolver`) is not installed")
    assert data["evolver"]["available"]
    for m in data["members"]:  # Evolver started from the final shape and kept its volume
        assert m["evolver"]["status"] == "ok"
        assert m["evolver"]["table"]["volume_ratio"] == pytest.approx(m["table"][-1]["volume_ratio"], rel=1e-6)
    football = members["football"]
    assert football["table"][-1]["pole_ratio"] >= 1.3  # it started from a football ...
    assert football["evolver"]["metrics"]["axis_ratio"] <= 1.01  # ... and surface tension rounds it
    assert members["paper"]["evolver"]["metrics"]["radius_deviation"] <= 0.01  # the tips go too
    assert all(m["evolver"]["kind"] == "round" for m in data["members"])
    assert data["finding"].endswith("Evolver rounds paper, football again: the deformation is the spring "
                                    "model's, not surface tension's.")


def test_surface_evolver_from_a_football(tmp_path):
    """Evolver alone, from a prolate mesh (a UV sphere stretched 3:1, like the spring model's
    football): the area minimum at its volume is the sphere of that volume (area checked)."""
    if not evolver.available():
        pytest.skip("Surface Evolver (`evolver`) is not installed")
    v, f = meshes.normalised(*meshes.uv_sphere(16, 16), 1.0)
    v = v * np.array([0.6, 0.6, 1.8])
    found = evolver.minimise(v, f)
    assert found is not None
    shape = trimesh.Trimesh(found, f, process=False)
    volume = meshes.signed_volume(v, f)
    assert shape.volume == pytest.approx(volume, rel=1e-6)
    sphere_area = (36 * np.pi * volume**2) ** (1 / 3)
    assert shape.area == pytest.approx(sphere_area, rel=0.01)  # the fixed mesh is 0.4% above the sphere
    s = np.trace(shape.moment_inertia) / 2 * np.eye(3) - shape.moment_inertia
    eig = np.linalg.eigvalsh(s)
    assert np.sqrt(eig[-1] / eig[0]) <= 1.01


def test_evolver_datafile_and_missing_command(monkeypatch):
    v, f = meshes.normalised(*meshes.icosphere(1), 1.0)
    text = evolver.datafile(v, f)
    n_edges = len(meshes.edges(f))
    assert f"\n{len(v)} " in text and f"\n{n_edges} " in text and "\nbodies\n1 1 2 3" in text
    assert f"volume {meshes.signed_volume(v, f):.17g}" in text
    monkeypatch.setattr(evolver, "COMMAND", "no-such-evolver-command")
    assert not evolver.available() and evolver.minimise(v, f) is None


def test_report_renders_without_evolver(tmp_path, monkeypatch):
    monkeypatch.setattr(evolver, "available", lambda: False)
    html_path = report.make_report(["icosphere"], tmp_path, progress=False,
                                   overrides=["run.steps=6", "report.checkpoints=[0, 3]"])
    data = json.loads((tmp_path / "report.json").read_text())
    (m,) = data["members"]
    assert not data["evolver"]["available"] and m["evolver"]["status"] == "not installed"
    assert "evolver" not in m["images"]
    assert [row["label"] for row in m["table"]] == [0, 3, 6]
    rows = [r for r in parse(html_path).tables["metrics"] if r[0] != "mesh"]
    assert rows[-1] == ["icosphere", "Surface Evolver"] + [report.NOT_INSTALLED] * len(report.TABLE)
    assert report.NOT_INSTALLED in (tmp_path / "report.md").read_text()


def test_a_non_empty_folder_is_refused_without_overwrite(tmp_path, monkeypatch):
    monkeypatch.setattr(evolver, "available", lambda: False)
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(BadInput, match="not empty.*--overwrite"):
        report.make_report(["icosphere"], tmp_path, overrides=["run.steps=2"], progress=False)
    assert not (tmp_path / "report.html").exists()
    report.make_report(["icosphere"], tmp_path, overrides=["run.steps=2"], progress=False, overwrite=True)
    assert (tmp_path / "report.html").is_file() and (tmp_path / "notes.txt").read_text() == "mine"


def test_one_camera_frames_every_member(default_report):
    html_path, data = default_report
    cams = {(m["camera"]["distance"], m["camera"]["fov"]) for m in data["members"]}
    assert len(cams) == 1 and data["camera"]["mode"] == "shared"
    for m in data["members"]:  # the largest shape (the football) fits: no droplet pixel on the border
        final = iio.imread(html_path.parent / m["images"]["final"])[..., :3].astype(int)
        background = final[0, 0]
        lit = np.abs(final - background).max(axis=-1) > 30
        assert lit.any() and not (lit[0].any() or lit[-1].any() or lit[:, 0].any() or lit[:, -1].any())
    # same camera: the icosphere and the paper's octasphere (both radius 1) look the same size
    def width(name):
        image = iio.imread(html_path.parent / by_name(data)[name]["images"]["first"])[..., :3].astype(int)
        lit = np.abs(image - image[0, 0]).max(axis=-1) > 30
        return lit.any(axis=0).sum()
    assert abs(width("paper") - width("icosphere")) <= 3


def test_steps_run_and_the_presets_own_steps_are_not_confused(default_report):
    html_path, data = default_report
    paper = by_name(data)["paper"]
    assert paper["steps"] == STEPS and paper["preset_steps"] == 100
    text = html_path.read_text(encoding="utf-8")
    assert f"{STEPS} steps here (the preset alone runs 100)" in text
    assert "100 steps" not in paper["description"]


def write(tmp_path, text, name="r.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("text,words", [
    ('[report]\nmembers = ["paper.toml"]\nbogus = 1\n', r"\[report\]: unknown key 'bogus'"),
    ('[report]\nmembers = "paper.toml"\n', r"\[report\] members: expected a list"),
    ('[report]\nmembers = []\n', "at least one preset"),
    ('[report]\nmembers = ["nope.toml"]\n', r"\[report\] members: preset 'nope.toml' not found"),
    ('[report]\nmembers = ["paper"]\ncheckpoints = [0, -5]\n', r"checkpoints: expected a list of steps"),
    ('[report]\nmembers = ["paper"]\n[shared.run]\nsteps = "many"\n', r"\[shared\]: \[run\] steps: expected an integer"),
    ('[report]\nmembers = ["paper"]\n[shared.bogus]\nx = 1\n', r"\[shared\]: unknown section 'bogus'"),
    ('extra = 1\n[report]\nmembers = ["paper"]\n', "unknown key 'extra'"),
    ('[report]\nmembers = ["compare-topology"]\n', "is a report preset"),
])
def test_bad_report_presets_name_file_and_key(tmp_path, text, words):
    path = write(tmp_path, text)
    with pytest.raises(BadInput, match=words) as info:
        report.load([path])
    assert "\n" not in str(info.value) and "r.toml" in str(info.value)


def test_shared_settings_and_overrides_reach_every_member(tmp_path):
    (tmp_path / "mine.toml").write_text('[mesh]\nkind = "icosphere"\nsubdivisions = 1\n')
    path = write(tmp_path, '[report]\nmembers = ["mine.toml", "football", "mine.toml"]\n[shared.run]\nsteps = 7\n'
                           '[shared.forces]\nmu = 0.1\n')
    settings, members = report.load([path], ["forces.mu=0.15"])
    assert [m.name for m in members] == ["mine", "football", "mine-2"]
    assert all(m.preset.run.steps == 7 and m.preset.forces.mu == 0.15 for m in members)
    assert settings.checkpoints == [0, 100]
    with pytest.raises(BadInput, match=r"\[run\] steps: expected an integer"):
        report.load([path], ["run.steps=x"])


def chromium(args, tmp_path, timeout=90):
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("chromium is not installed")
    base = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--no-first-run", "--enable-logging=stderr", "--v=0",
            f"--user-data-dir={tmp_path / 'chromium-profile'}"]
    return subprocess.run(base + args, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


PROBE = """<script>
window.addEventListener("load", function () {
  var broken = [];
  for (var i = 0; i < document.images.length; i++) {
    var im = document.images[i];
    if (!im.complete || im.naturalWidth === 0) broken.push(im.getAttribute("src"));
  }
  var out = document.createElement("pre");
  out.id = "probe";
  out.textContent = JSON.stringify({images: document.images.length, broken: broken,
                                    rows: document.querySelectorAll("#metrics tbody tr").length});
  document.body.appendChild(out);
});
</script>"""


def test_a_real_browser_shows_the_report(default_report, tmp_path):
    html_path, data = default_report
    alone = tmp_path / "alone"  # report.html copied on its own: it must still show everything
    alone.mkdir()
    html_path = Path(shutil.copy(html_path, alone / "report.html"))
    shot = tmp_path / "page.png"
    done = chromium([f"--screenshot={shot}", "--window-size=1200,2400", html_path.resolve().as_uri()], tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "CONSOLE" not in done.stderr  # no script errors, no blocked loads reported to the console
    image = iio.imread(shot)[..., :3]
    assert image.shape[:2] == (2400, 1200)
    colours = np.unique(image.reshape(-1, 3), axis=0)
    assert len(colours) > 2000  # text, tables, plots and renders, not a blank page
    white = (image > 245).all(axis=2)
    assert 0.05 < 1 - white.mean() < 0.95
    top = image[:900]  # the summary and metrics tables: dark text and grey rules on white
    assert ((top < 80).all(axis=2)).mean() > 0.003

    # The same page with a probe script appended: every image decoded by the browser.
    probe = html_path.parent / "probe.html"
    probe.write_text(html_path.read_text(encoding="utf-8").replace("</body>", PROBE + "</body>"), encoding="utf-8")
    done = chromium(["--dump-dom", "--virtual-time-budget=5000", probe.resolve().as_uri()], tmp_path)
    probe.unlink()
    assert done.returncode == 0, done.stderr[-2000:]
    page = parse_text(done.stdout)
    assert page.probe is not None, done.stdout[-2000:]
    result = json.loads(page.probe)
    assert result["broken"] == []
    assert result["images"] == len(report.PLOTS) + images_per_member() * len(data["members"])
    assert result["rows"] == sum(len(m["table"]) + 2 for m in data["members"])  # + surface tension, Evolver


class ProbePage(HTMLParser):
    def __init__(self):
        super().__init__()
        self.probe, self._in = None, False

    def handle_starttag(self, tag, attrs):
        self._in = tag == "pre" and dict(attrs).get("id") == "probe"

    def handle_data(self, data):
        if self._in:
            self.probe = (self.probe or "") + data

    def handle_endtag(self, tag):
        self._in = False


def parse_text(text) -> ProbePage:
    page = ProbePage()
    page.feed(text)
    return page


def test_a_diverging_member_is_reported_not_fatal(tmp_path, monkeypatch):
    from tifluid.kernels import solver
    from tifluid.core.errors import Diverged

    step = solver.Simulation.step

    def blow_up_after_four(self, n=1):
        if self.step_count >= 4:
            raise Diverged("non-finite positions", self.step_count + 1)
        step(self, n)

    monkeypatch.setattr(solver.Simulation, "step", blow_up_after_four)
    monkeypatch.setattr(evolver, "available", lambda: False)
    report.make_report(["football"], tmp_path, overrides=["run.steps=10"], progress=False)
    (m,) = json.loads((tmp_path / "report.json").read_text())["members"]
    assert (m["status"], m["steps"], m["requested_steps"]) == ("diverged", 4, 10)
    assert m["verdict"]["text"].startswith("diverged at step 5; before that it ")
    assert [r["label"] for r in m["table"]] == [0, 4] and m["images"]["sheet_steps"][-1] == 4
    assert "diverged at step 5" in (tmp_path / "report.html").read_text()
