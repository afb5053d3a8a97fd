"""What `tifluid report` measures on every member with several droplets, from its metric rows
alone: the droplet count and each droplet's volume (by id, from its own mesh) over the run, and
the merges and splits. A model's own sections (the liquid's energies and modes) come from its
plugin (tifluid.models.registry.ReportSection).

Each member's result is a dict of numbers (report.json) and a `section` the pages show:
{"title", "lines", "table": {"head", "rows"} or None, "images": [(path, caption)]}.
"""
from __future__ import annotations

import numpy as np

TOPOLOGY_EVENTS = ("merge", "split")


def _volumes_by_id(run) -> dict:
    ids = sorted({r["droplet"] for rows in run.rows for r in rows})
    return {i: [next((r["droplet_volume"] for r in rows if r["droplet"] == i), None) for rows in run.rows]
            for i in ids}


def droplets(run, timed: bool, plot_path: str) -> dict:
    """The droplet count, each droplet's volume over the run, and the merge and split events
    (against simulated time for a timed model, else steps)."""
    counts = [len(rows) for rows in run.rows]
    volumes = _volumes_by_id(run)
    total0 = sum(r["droplet_volume"] for r in run.rows[0])
    total1 = sum(r["droplet_volume"] for r in run.rows[-1])
    events = [e for e in run.events if e.get("kind") in TOPOLOGY_EVENTS]
    rows = []
    for e in events:
        if e["kind"] == "merge":
            what = f"{e['ids'][0]} + {e['ids'][1]} → {e['id']}"
            vols = f"{e['volumes'][0]:.4g} + {e['volumes'][1]:.4g} → {e['volume']:.4g}"
        else:
            what = f"{e['id']} → {' + '.join(map(str, e['ids']))}"
            vols = f"{e['volume']:.4g} → {' + '.join(f'{v:.4g}' for v in e['volumes'])}"
        rows.append([e["kind"], str(e["step"]), f"{e['time']:.4g}" if timed else "—", what, vols])
    remeshes = sum(e.get("kind") == "remesh" for e in run.events)
    lines = [f"Droplets: {counts[0]} at the start, {counts[-1]} at the end; "
             f"{len(events)} merge/split events" + (f", {remeshes} remeshes" if remeshes else "") + ".",
             f"Total volume at the end / at the start: {total1 / total0:.6f}."]
    out = {"counts": counts, "volumes": {str(i): v for i, v in volumes.items()},
           "events": events, "total_volume_ratio": total1 / total0,
           "x": "time" if timed else "step"}
    out["section"] = {"title": "Droplets over the run", "lines": lines,
                      "table": {"head": ["event", "step", "time (s)", "droplets", "volumes (m³)"], "rows": rows}
                      if rows else None,
                      "images": [(plot_path, "droplet count and each droplet's volume; events marked")]}
    return out


# ------------------------------------------------------------------------------------------
# Plots (matplotlib, Agg), as RGB arrays
# ------------------------------------------------------------------------------------------

def _figure(rows: int = 1):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.4, 3.4 if rows == 1 else 4.6), dpi=100)
    return fig, FigureCanvasAgg(fig)


def _image(fig, canvas) -> np.ndarray:
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def droplet_plot(run, found: dict, name: str) -> np.ndarray:
    """Droplet count (top) and each droplet's volume (bottom) over the run, events marked."""
    fig, canvas = _figure(rows=2)
    top, bottom = fig.subplots(2, 1, sharex=True)
    key = found["x"]
    x = [rows[0][key] for rows in run.rows]
    top.step(x, found["counts"], where="post", color="k", linewidth=1.6)
    top.set_ylabel("droplets")
    top.set_ylim(0, max(found["counts"]) + 0.5)
    top.set_yticks(range(max(found["counts"]) + 1))
    top.set_title(f"{name}: droplets")
    for i, v in found["volumes"].items():
        pts = [(a, b) for a, b in zip(x, v) if b is not None]
        bottom.plot(*zip(*pts), label=f"droplet {i}", linewidth=1.6, marker="o" if len(pts) < 30 else None,
                    markersize=3)
    for e in found["events"]:
        for ax in (top, bottom):
            ax.axvline(e[key], color="0.45", linestyle="--", linewidth=1)
    bottom.set_xlabel("time (s)" if key == "time" else "step")
    bottom.set_ylabel("volume (m³)")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    bottom.legend(fontsize=8)
    return _image(fig, canvas)
