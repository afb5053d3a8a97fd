"""`tifluid report`: the default comparison runs, its HTML carries report.json's numbers, the
verdicts follow the numbers, Surface Evolver (when installed) keeps every mesh round, and a real
headless browser shows the page."""
import json
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from tifluid import evolver, meshes, report
from tifluid.errors import BadInput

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
    assert summary == [[m["name"], str(m["vertices"]), str(m["steps"]), m["verdict"]["text"], m["evolver"]["text"]]
                       for m in data["members"]]
    md = (html_path.parent / "report.md").read_text().splitlines()
    for row in md_rows:
        assert "| " + " | ".join(row) + " |" in md


def test_every_image_exists_and_is_a_png(default_report):
    html_path, data = default_report
    page = parse(html_path)
    folder = html_path.parent
    assert len(page.images) == len(report.PLOTS) + 3 * len(data["members"])
    referenced = set(data["plots"].values()) | {m["images"][k] for m in data["members"]
                                                for k in ("first", "final", "sheet")}
    assert set(page.images) == referenced
    for src in page.images:
        assert "://" not in src and not src.startswith("/")  # beside the HTML, no URLs
        path = folder / src
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        image = iio.imread(path)
        assert image.ndim == 3 and image.shape[2] in (3, 4) and image.std() > 5  # not blank
    first = iio.imread(folder / data["members"][0]["images"]["first"])
    sheet = iio.imread(folder / data["members"][0]["images"]["sheet"])
    assert sheet.shape[0] > first.shape[0] and sheet.shape[1] > 3 * first.shape[1]  # 2 rows of 4
    assert not any(p.name.startswith(".") for p in folder.rglob("*"))  # no temporary files left


def test_verdicts_follow_the_numbers(default_report):
    _, data = default_report
    members = by_name(data)
    football, ico = members["football"], members["icosphere"]
    assert football["table"][-1]["pole_ratio"] >= 1.3
    assert football["verdict"]["kind"] == "prolate" and "prolate along the pole axis" in football["verdict"]["text"]
    assert f"{football['table'][-1]['pole_ratio']:.3f}" in football["verdict"]["text"]
    assert ico["verdict"] == {"kind": "round", "text": report.verdict(ico["table"][-1], ico["table"][0])["text"]}
    assert ico["verdict"]["text"].startswith("stays round: sphericity 0.99")
    assert members["football-fixed"]["verdict"]["kind"] == "round"
    assert "Spring model: 3 of 4 meshes round; football prolate." in data["finding"]
    for m in data["members"]:  # every verdict is recomputed from the numbers it shows
        final = {k: m["series"][k][-1] for k in m["series"]}
        assert m["verdict"]["kind"] == report.shape_kind(final)


@pytest.mark.parametrize("values,kind,words", [
    (dict(axis_ratio=1.02, sphericity=0.998, pole_ratio=1.0), "round", "round: sphericity 0.9980"),
    (dict(axis_ratio=3.5, sphericity=0.82, pole_ratio=3.5), "prolate", "pole ratio 3.500"),
    (dict(axis_ratio=1.46, sphericity=0.93, pole_ratio=0.685), "oblate", "oblate"),
    (dict(axis_ratio=1.45, sphericity=0.964, pole_ratio=1.02), "uneven", "axis ratio 1.450"),
    (dict(axis_ratio=1.01, sphericity=0.96, pole_ratio=1.01), "uneven", "uneven"),  # not round enough
    (dict(axis_ratio=1.10, sphericity=0.99, pole_ratio=1.10), "prolate", "prolate"),
])
def test_verdict_thresholds(values, kind, words):
    v = report.verdict(values, start=dict(axis_ratio=1.0, sphericity=1.0, pole_ratio=1.0))
    assert v["kind"] == kind and words in v["text"]
    assert v["text"].startswith("stays" if kind == "round" else "becomes")


def test_surface_evolver_keeps_every_mesh_round(default_report):
    _, data = default_report
    members = by_name(data)
    if not evolver.available():
        assert all(m["evolver"]["text"] == report.NOT_INSTALLED for m in data["members"])
        pytest.skip("Surface Evolver (`evolver`) is not installed")
    assert data["evolver"]["available"]
    assert members["icosphere"]["evolver"]["metrics"]["sphericity"] >= 0.998
    assert members["football"]["evolver"]["metrics"]["axis_ratio"] <= 1.01
    assert members["football"]["evolver"]["kind"] == "round"  # the football is the spring model's
    assert data["finding"].endswith("not from surface tension.")
    for m in data["members"]:
        assert m["evolver"]["status"] == "ok"
        assert m["evolver"]["table"]["volume_ratio"] == pytest.approx(1.0, abs=1e-6)  # same volume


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
    assert [row["label"] for row in m["table"]] == [0, 3, 6]
    rows = [r for r in parse(html_path).tables["metrics"] if r[0] != "mesh"]
    assert rows[-1] == ["icosphere", "Surface Evolver"] + [report.NOT_INSTALLED] * len(report.TABLE)
    assert report.NOT_INSTALLED in (tmp_path / "report.md").read_text()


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
    assert result["broken"] == [] and result["images"] == len(report.PLOTS) + 3 * len(data["members"])
    assert result["rows"] == sum(len(m["table"]) + 1 for m in data["members"])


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
    from tifluid import solver
    from tifluid.errors import Diverged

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
