"""What `tifluid report` measures on a member resting on walls (its preset has `[[walls]]`),
from its last metric rows alone: per droplet and wall it touches,

- Young's angle (the wall's `contact_angle`) beside the angle measured by the local fit at the
  contact line (mean over the line, min and max);
- for a droplet on one wall (a cap), the exact zero-gravity spherical cap of the same volume V
  (the row's `volume`): R from V = πR³(2 − 3cosθ + cos³θ)/3, base radius a = R·sinθ, height
  h = R(1 − cosθ), wetted area πa², beside the measured height and base radius and their
  relative errors. A droplet on several walls (a bridge) has no cap to compare with.

`walls(rows, preset)` gives one member's numbers (report.json); `section(members)` the table
that sets every wall member's angles side by side, in the pages' section form
{"title", "lines", "table": {"head", "rows"}, "images": []}.
"""
from __future__ import annotations

import math

from tifluid.geometry.meshes import cap_radius

KEYS = ("contact_angle", "contact_angle_min", "contact_angle_max", "cap_height", "base_radius", "wetted_area")
HEAD = ("mesh", "droplet", "wall", "Young θ (°)", "measured θ mean (°)", "min / max (°)", "mean − Young (°)",
        "height h", "exact cap h", "h error", "base radius a", "exact cap a", "a error")


def exact_cap(theta_deg: float, volume: float) -> dict:
    """The zero-gravity spherical cap of contact angle θ holding `volume`: radius, base radius,
    height and wetted (base) area."""
    c = math.cos(math.radians(theta_deg))
    r = cap_radius(theta_deg, volume)
    a = r * math.sin(math.radians(theta_deg))
    return {"radius": r, "base_radius": a, "height": r * (1 - c), "wetted_area": math.pi * a * a}


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def walls(rows: list, preset) -> list:
    """Per droplet row of the last step (`rows`) and wall it touches: the measured numbers, Young's
    angle, and for a droplet on one wall the exact cap of its volume and the relative errors."""
    out = []
    for row in rows:
        touched = [k for k in range(len(preset.walls)) if _finite(row.get(f"wall{k}_contact_angle"))]
        for k in touched:
            young = preset.walls[k].contact_angle
            m = {key: row[f"wall{k}_{key}"] for key in KEYS}
            entry = {"droplet": row["droplet"], "wall": k, "young": young, "volume": row["volume"],
                     "walls_touched": len(touched), **m, "angle_error": m["contact_angle"] - young,
                     "cap": None, "height_error": None, "base_error": None, "wetted_area_error": None}
            if len(touched) == 1:
                cap = entry["cap"] = exact_cap(young, row["volume"])
                entry["height_error"] = m["cap_height"] / cap["height"] - 1
                entry["base_error"] = m["base_radius"] / cap["base_radius"] - 1
                entry["wetted_area_error"] = m["wetted_area"] / cap["wetted_area"] - 1
            out.append(entry)
    return out


def _pct(x) -> str:
    return "—" if x is None else f"{100 * x:+.2f}%"


def _length(x) -> str:
    return "—" if x is None else f"{x:.4f}"


def row_cells(name: str, w: dict) -> list:
    """One wall's row of the table, as cell texts."""
    cap = w["cap"] or {}
    return [name, str(w["droplet"]), str(w["wall"]), f"{w['young']:.2f}", f"{w['contact_angle']:.2f}",
            f"{w['contact_angle_min']:.2f} / {w['contact_angle_max']:.2f}", f"{w['angle_error']:+.2f}",
            _length(w["cap_height"]), _length(cap.get("height")), _pct(w["height_error"]),
            _length(w["base_radius"]), _length(cap.get("base_radius")), _pct(w["base_error"])]


def section(members: list) -> dict | None:
    """The Walls section over every member with walls (their "walls" entries); None without any."""
    shown = [m for m in members if m.get("walls")]
    if not shown:
        return None
    rows = [row_cells(m["name"], w) for m in shown for w in m["walls"]]
    lines = ["Young's angle is each wall's contact_angle in the preset; the measured angle is the local fit "
             "at every contact-line vertex at the last step (mean over the line, min / max).",
             "A droplet on one wall is set beside the exact zero-gravity spherical cap of its volume V: R from "
             "V = πR³(2 − 3cosθ + cos³θ)/3, base radius a = R·sinθ, height h = R(1 − cosθ) (θ: Young's "
             "angle); errors are measured / exact − 1. A droplet on several walls (a bridge) has no cap to "
             "compare with (—)."]
    return {"title": "Walls: contact angles and the exact cap", "lines": lines,
            "table": {"head": list(HEAD), "rows": rows}, "images": []}
