"""`tifluid report` on drops resting on a wall: the Walls table in report.html and report.md.

References come from outside the code under test: each member's own metrics.csv (its last
step), Young's angle read from the preset file with tomllib, and the exact zero-gravity cap
written out here: R from V = πR³(2 − 3cosθ + cos³θ)/3, a = R·sinθ, h = R(1 − cosθ). Two shipped
presets at 300 vertices: `sessile` (90°, a hemisphere) and `hydrophobic` (150°)."""
import csv
import html
import json
import math
import re
import tomllib
from types import SimpleNamespace

import pytest

from tifluid.report import compose as report
from tifluid.report import walls as report_walls

MEMBERS = ("sessile", "hydrophobic")


@pytest.fixture(scope="module")
def walls_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    report.make_report(list(MEMBERS), out, ["mesh.vertices=300"], progress=False)
    return out, json.loads((out / "report.json").read_text())


def cap(theta_deg, volume):
    c = math.cos(math.radians(theta_deg))
    r = (3 * volume / (math.pi * (2 - 3 * c + c ** 3))) ** (1 / 3)
    return r * math.sin(math.radians(theta_deg)), r * (1 - c)  # base radius, height


def last_row(path):
    rows = [r for r in csv.DictReader(path.open()) if r["droplet"] == "0"]
    return {k: float(v) for k, v in max(rows, key=lambda r: int(r["step"])).items() if v != ""}


def md_rows(text):
    """The Walls table of report.md, as cell lists (header and rule left out)."""
    part = text.split("## Walls", 1)[1].split("\n## ", 1)[0]
    lines = [l for l in part.splitlines() if l.startswith("| ")]
    return [[c.strip() for c in l.strip("|").split("|")] for l in lines[1:]]


def html_rows(text):
    table = re.search(r'<table id="walls">(.*?)</table>', text, re.S).group(1)
    body = table.split("<tbody>", 1)[1]
    return [[html.unescape(c) for c in re.findall(r"<td>(.*?)</td>", r)] for r in re.findall(r"<tr>(.*?)</tr>", body)]


def expected(out, member):
    """The row's numbers recomputed from metrics.csv, the preset file and the cap formula."""
    m = last_row(out / member["name"] / "metrics.csv")
    young = tomllib.loads(open(member["preset"]).read())["walls"][0]["contact_angle"]
    a, h = cap(young, m["volume"])
    return {"young": young, "mean": m["wall0_contact_angle"], "min": m["wall0_contact_angle_min"],
            "max": m["wall0_contact_angle_max"], "h": m["wall0_cap_height"], "h_cap": h,
            "h_err": 100 * (m["wall0_cap_height"] / h - 1), "a": m["wall0_base_radius"], "a_cap": a,
            "a_err": 100 * (m["wall0_base_radius"] / a - 1)}


def test_the_section_is_in_both_pages_and_both_agree(walls_report):
    out, _ = walls_report
    md, page = (out / "report.md").read_text(), (out / "report.html").read_text()
    assert "## Walls: contact angles and the exact cap" in md
    assert "<h2>Walls: contact angles and the exact cap</h2>" in page
    rows = md_rows(md)
    assert [r[0] for r in rows] == list(MEMBERS)
    assert html_rows(page) == rows


def test_printed_numbers_match_metrics_csv_and_the_cap_formula(walls_report):
    out, data = walls_report
    rows = {r[0]: r for r in md_rows((out / "report.md").read_text())}
    for member in data["members"]:
        e, r = expected(out, member), rows[member["name"]]
        assert r[1:3] == ["0", "0"]  # droplet 0 on wall 0
        lo, hi = map(float, r[5].split(" / "))
        angles = [float(r[3]), float(r[4]), lo, hi, float(r[6])]
        assert angles == pytest.approx([e["young"], e["mean"], e["min"], e["max"], e["mean"] - e["young"]],
                                       abs=0.005 + 1e-9)
        lengths = [float(r[k]) for k in (7, 8, 10, 11)]
        assert lengths == pytest.approx([e["h"], e["h_cap"], e["a"], e["a_cap"]], abs=5e-5 + 1e-12)
        errors = [float(r[k].rstrip("%")) for k in (9, 12)]
        assert errors == pytest.approx([e["h_err"], e["a_err"]], abs=0.005 + 1e-9)


def test_the_exact_cap_is_the_right_drop(walls_report):
    """90°: the hemisphere of V = 2π/3 (R = 1, h = a = 1); the settled drops lie near their caps."""
    out, data = walls_report
    for member in data["members"]:
        e = expected(out, member)
        if e["young"] == 90:
            assert (e["h_cap"], e["a_cap"]) == pytest.approx((1.0, 1.0), rel=1e-6)
        assert abs(e["h_err"]) < 1.0 and abs(e["a_err"]) < 5.0 and abs(e["mean"] - e["young"]) < 3.0


def test_evolver_is_skipped_with_its_reason(walls_report):
    _, data = walls_report
    for member in data["members"]:
        assert member["evolver"]["status"] == "walls"
        assert "open on a wall" in member["evolver"]["text"]


def test_a_bridge_has_no_cap_and_members_without_walls_no_section():
    walls = [SimpleNamespace(contact_angle=90.0), SimpleNamespace(contact_angle=60.0)]
    row = {"droplet": 0, "volume": 4.0} | {f"wall{k}_{key}": 1.0 + k for k in (0, 1) for key in report_walls.KEYS}
    found = report_walls.walls([row], SimpleNamespace(walls=walls))
    assert [(w["wall"], w["young"], w["cap"], w["height_error"]) for w in found] == [(0, 90.0, None, None),
                                                                                   (1, 60.0, None, None)]
    row["wall1_contact_angle"] = float("nan")  # on wall 0 only: a cap
    (only,) = report_walls.walls([row], SimpleNamespace(walls=walls))
    assert only["cap"]["height"] == pytest.approx(cap(90.0, 4.0)[1])
    assert report_walls.section([{"name": "sphere", "walls": None}]) is None
