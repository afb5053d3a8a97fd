"""A sweep's own files: sweep.csv (one row per point), sweep.json (the resolved sweep, versions,
the scheduler's address, timings, the rows), sweep.png (the plot: measured points over the
theory's line) and sweep.html (self-contained: the plot and the table). Each written whole."""
from __future__ import annotations

import base64
import csv
import html
import io
import math

from tifluid.io import files as fileio

TAIL = ("status", "message", "wall_s", "worker", "folder")


def cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list):
        return " ".join(cell(v) for v in value)
    return str(value)


def table_columns(keys: list, measure_columns: list) -> list:
    return ["point", *keys, *measure_columns, *TAIL]


def csv_text(rows: list, columns: list) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([cell(row.get(c)) for c in columns])
    return buf.getvalue()


def finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def plot_png(rows: list, plot: dict, title: str) -> bytes | None:
    """The plot (plot_figure) as PNG bytes; None without a [sweep.plot]."""
    if not plot:
        return None
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    buf = io.BytesIO()
    FigureCanvasAgg(plot_figure(rows, plot, title)).print_png(buf)
    return buf.getvalue()


def plot_figure(rows: list, plot: dict, title: str):
    """A matplotlib Figure: y over x for the points that have both (one labelled series of points
    and lines per value of plot["series"], if it names a key), the theory's values as a line
    through the same x."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=(6.0, 4.0), dpi=100)
    ax = fig.add_subplot()
    x, y, theory, series = plot["x"], plot["y"], plot.get("theory"), plot.get("series")
    error = y.endswith(".error")
    column = f"{y[:-len('.error')]}_error" if error else y
    if theory and not error:
        line = sorted((r[x], r[theory]) for r in rows if finite(r.get(x)) and finite(r.get(theory)))
        if line:
            ax.plot(*zip(*line), color="0.3", linewidth=1.4, label=f"theory: {theory}")
    groups: dict = {}
    for r in rows:
        if finite(r.get(x)) and finite(r.get(column)):
            groups.setdefault(cell(r.get(series)) if series else "", []).append((r[x], r[column]))
    for name, good in groups.items():
        good.sort()
        ys = [abs(g[1]) if error and plot["log_y"] else g[1] for g in good]
        ax.plot([g[0] for g in good], ys, "o-" if series else "o", label=f"{series} = {name}" if series else f"measured: {y}")
    ax.set_xscale("log" if plot["log_x"] else "linear")
    ax.set_yscale("log" if plot["log_y"] else "linear")
    if not plot["log_x"] and rows and all(isinstance(r.get(x), int) and not isinstance(r.get(x), bool) for r in rows):
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # a mode, a level: no tick between two
    ax.set_xlabel(x)
    ax.set_ylabel(f"|{y}|" if error and plot["log_y"] else y)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    if groups:
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def html_text(title: str, description: str, rows: list, columns: list, png: bytes | None) -> str:
    """One page: the title, the description, the plot (inline) and the table."""
    esc = html.escape
    head = "".join(f"<th>{esc(c)}</th>" for c in columns)
    body = "".join("<tr>" + "".join(f"<td>{esc(shown(row.get(c)))}</td>" for c in columns) + "</tr>\n" for row in rows)
    figure = (f'<img alt="{esc(title)} plot" src="data:image/png;base64,{base64.b64encode(png).decode()}">'
              if png else "")
    return (f"<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>{esc(title)}</title>\n"
            "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse;font-size:13px}"
            "td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}</style></head>\n"
            f"<body><h1>{esc(title)}</h1>\n<p>{esc(description)}</p>\n{figure}\n"
            f"<table><tr>{head}</tr>\n{body}</table>\n</body></html>\n")


def shown(value) -> str:
    return f"{value:.6g}" if isinstance(value, float) else cell(value)


def write_all(out, record: dict, rows: list, columns: list, pages: bool = True) -> None:
    """sweep.csv, sweep.json, and with `pages` sweep.png (with a plot) and sweep.html into `out`
    (an interrupted sweep skips the pages: matplotlib alone takes about a second to load)."""
    sweep = record["sweep"]
    fileio.write_text(out / "sweep.csv", csv_text(rows, columns))
    fileio.write_json(out / "sweep.json", record | {"rows": rows})
    if not pages:
        return
    png = plot_png(rows, sweep["plot"], sweep["name"])
    if png:
        fileio.write_bytes(out / "sweep.png", png)
    fileio.write_text(out / "sweep.html", html_text(sweep["name"], sweep["description"], rows, columns, png))
