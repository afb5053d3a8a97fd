"""`tifluid report` on the physical models: a liquid member's energies and modes with Rayleigh's
period, a viscous member's decay against Lamb's, and a merging pair's droplet count and volumes.

References come from outside the code under test: Rayleigh's and Lamb's formulas written out
here, zero crossings and a damped-cosine fit transcribed in numpy/scipy here from metrics.csv,
and droplet volumes from trimesh on final.ply. A dimensionless drop (γ = ρ = R = 1, 162
vertices) runs 2.5 time units, a little more than one l = 2 period (2.22)."""
import csv
import json
import math
import re

import numpy as np
import pytest
import trimesh
from scipy.optimize import least_squares

from tifluid.report import compose as report

NU = 0.02  # dimensionless kinematic viscosity: Lamb's l = 2 rate 5ν/R² = 0.1 per unit time
DIMENSIONLESS = """name = "physics"
[report]
members = ["wobble.toml", "viscous.toml", "merge-unequal"]
[shared.mesh]
subdivisions = 2
"""
LIQUID = """name = "{name}"
[mesh]
kind = "icosphere"
radius = 1.0
mode = 2
amplitude = 0.05
[forces]
model = "liquid"
[fluid]
surface_tension = 1.0
density = 1.0
viscosity = {nu}
[run]
dtype = "f64"
duration = 2.5
"""


@pytest.fixture(scope="module")
def physics_report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("presets")
    (folder / "wobble.toml").write_text(LIQUID.format(name="wobble-dimensionless", nu=0.0))
    (folder / "viscous.toml").write_text(LIQUID.format(name="viscous", nu=NU))
    (folder / "r.toml").write_text(DIMENSIONLESS)
    out = tmp_path_factory.mktemp("report")
    html_path = report.make_report([str(folder / "r.toml")], out, progress=False)
    data = json.loads((out / "report.json").read_text())
    return html_path, {m["name"]: m for m in data["members"]}


def read_csv(path):
    with open(path, newline="") as f:
        return [{k: float(v) if v not in ("", None) else None for k, v in r.items()} for r in csv.DictReader(f)]


def rayleigh(l, gamma, rho, radius):
    return 2 * math.pi / math.sqrt(l * (l - 1) * (l + 2) * gamma / (rho * radius**3))


def crossings(t, y):
    out = []
    for k in range(len(y) - 1):
        if y[k] * y[k + 1] < 0:
            out.append(t[k] + (t[k + 1] - t[k]) * (0 - y[k]) / (y[k + 1] - y[k]))
    return out


def fitted(t, y, period):
    """(period, decay rate) of y = e^(−λt)(A cos ωt + B sin ωt) + c, least squares from Rayleigh's ω."""
    t = np.asarray(t) - t[0]

    def residual(p):
        lam, w, a, b, c = p
        return np.exp(-lam * t) * (a * np.cos(w * t) + b * np.sin(w * t)) + c - y

    fit = least_squares(residual, [0.0, 2 * math.pi / period, y[0], 0.0, 0.0], xtol=1e-14, ftol=1e-14)
    return 2 * math.pi / fit.x[1], fit.x[0]


def liquid_series(html_path, member):
    rows = [r for r in read_csv(html_path.parent / member["files"]["metrics"]) if r["droplet"] == 0]
    return np.array([r["time"] for r in rows]), np.array([r["mode_l2"] for r in rows]), rows


def test_the_page_is_self_contained_with_the_new_sections(physics_report):
    html_path, members = physics_report
    text = html_path.read_text(encoding="utf-8")
    sources = re.findall(r'src="([^"]*)"', text)
    assert sources and all(s.startswith("data:image/png;base64,") for s in sources)
    assert not re.search(r"<(link|script|iframe)\b|https?://|href=", text)
    assert text.count("Liquid: energies and modes over time") == 2
    assert text.count("Droplets over the run") == 1
    for m in members.values():
        for key in ("liquid", "droplets"):
            for path, _ in (m[key] or {"section": {"images": []}})["section"]["images"]:
                assert (html_path.parent / path).is_file()  # also beside the Markdown
                assert f"]({path})" in (html_path.parent / "report.md").read_text()
    assert members["merge-unequal"]["liquid"] is None and members["wobble-dimensionless"]["droplets"] is None


def test_the_period_printed_is_measured_from_metrics_csv_and_matches_rayleigh(physics_report):
    html_path, members = physics_report
    m = members["wobble-dimensionless"]
    t, y, rows = liquid_series(html_path, m)
    radius = (3 * rows[0]["volume"] / (4 * math.pi)) ** (1 / 3)
    period = rayleigh(2, 1.0, 1.0, radius)
    assert period == pytest.approx(2.2214, abs=1e-3)
    c = crossings(t, y)
    assert len(c) >= 2 and t[-1] > period  # the run sees a whole period
    measured = 2 * (c[-1] - c[0]) / (len(c) - 1)
    fit_period, fit_rate = fitted(t, y, period)
    found = m["liquid"]
    assert found["rayleigh_period"] == pytest.approx(period, rel=1e-9)
    assert found["crossings"] == len(c) and found["crossing_period"] == pytest.approx(measured, rel=1e-9)
    assert found["fit_period"] == pytest.approx(fit_period, rel=1e-4)
    text = html_path.read_text(encoding="utf-8")
    assert f"T_2 = {period:.4g} s" in text and f"give T = {measured:.4g} s" in text
    assert f"{100 * (measured / period - 1):+.2f}%" in text
    # the liquid itself: within 2% of Rayleigh's at 162 vertices (the issue asks 1.1% at 642)
    assert abs(measured / period - 1) < 0.02 and abs(fit_period / period - 1) < 0.02
    assert abs(fit_rate) < 0.01  # inviscid: no decay to speak of


def test_the_viscous_decay_rate_is_measured_and_stated_against_lamb(physics_report):
    html_path, members = physics_report
    m = members["viscous"]
    t, y, rows = liquid_series(html_path, m)
    radius = (3 * rows[0]["volume"] / (4 * math.pi)) ** (1 / 3)
    lamb = (2 - 1) * (2 * 2 + 1) * NU / radius**2
    fit_period, fit_rate = fitted(t, y, rayleigh(2, 1.0, 1.0, radius))
    found = m["liquid"]
    assert found["lamb_rate"] == pytest.approx(lamb, rel=1e-9)
    assert found["fit_rate"] == pytest.approx(fit_rate, rel=1e-3)
    assert abs(fit_rate / lamb - 1) < 0.10  # the target for l = 2
    text = html_path.read_text(encoding="utf-8")
    assert f"{lamb:.4g} /s; measured {fit_rate:.4g} /s" in text


def test_the_energies_plotted_are_the_runs(physics_report):
    html_path, members = physics_report
    _, _, rows = liquid_series(html_path, members["wobble-dimensionless"])
    total = np.array([r["energy_total"] for r in rows])
    assert np.allclose(total, [r["kinetic_energy"] + r["surface_energy"] for r in rows], rtol=1e-12)
    swing = max(r["kinetic_energy"] for r in rows)
    assert swing > 0 and np.ptp(total) < 0.2 * swing  # energy goes back and forth, the total stays
    m = members["wobble-dimensionless"]
    assert m["times"]["run_s"] > 0 and m["evolver"]["status"] == "liquid"


def test_droplet_count_volumes_and_the_merge_event(physics_report):
    html_path, members = physics_report
    m = members["merge-unequal"]
    rows = read_csv(html_path.parent / m["files"]["metrics"])
    steps = sorted({int(r["step"]) for r in rows})
    counts = [sum(1 for r in rows if r["step"] == s) for s in steps]
    found = m["droplets"]
    assert found["counts"] == counts and counts[0] == 2 and counts[-1] == 1
    (event,) = found["events"]
    assert event["kind"] == "merge" and event["step"] == counts.index(1)
    text = html_path.read_text(encoding="utf-8")
    assert f"<td>merge</td><td>{event['step']}</td>" in text
    # volumes: the start's are two spheres (icospheres of radii 1 cm and 0.5 cm); the end's is
    # the merged drop's own mesh, through trimesh
    final = trimesh.load(html_path.parent / m["files"]["final_mesh"], process=False)
    start = [r["volume"] for r in rows if r["step"] == 0]
    assert found["volumes"]["0"][0] == pytest.approx(start[0], rel=1e-12)
    assert found["volumes"]["1"][0] == pytest.approx(start[1], rel=1e-12)
    assert found["volumes"]["1"][-1] is None  # droplet 1 merged into 0
    assert found["volumes"]["0"][-1] == pytest.approx(final.volume, rel=1e-9)
    assert found["total_volume_ratio"] == pytest.approx(final.volume / sum(start), rel=1e-9)
    assert abs(final.volume / sum(start) - 1) < 1e-9  # the constraint restored the summed volume
    assert f"{final.volume / sum(start):.6f}" in text
