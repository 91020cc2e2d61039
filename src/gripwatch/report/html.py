"""One self-contained HTML report of a run: summary, metrics, events, figures.

Self-contained means it opens offline: the figures are embedded as base64 PNG ``data:`` URIs,
the CSS is inline, there is no script, no web font and no link to any other file. (Inline SVG
would carry the ``http://www.w3.org/2000/svg`` namespace URI, so PNG is used.)
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Container, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from gripwatch.wheels import WHEEL_NAMES

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 2em auto;
       max-width: 1150px; color: #222; line-height: 1.4; padding: 0 1em; }
h1 { font-size: 1.6em; border-bottom: 2px solid #444; padding-bottom: .2em; }
h2 { font-size: 1.25em; margin-top: 1.8em; border-bottom: 1px solid #bbb; }
h3 { font-size: 1.05em; margin-bottom: .3em; }
table { border-collapse: collapse; margin: .5em 0 1em 0; font-size: .9em; }
th, td { border: 1px solid #ccc; padding: .25em .6em; text-align: right; }
th { background: #f0f0f0; }
td.text, th.text { text-align: left; }
tr.limit td { background: #fde0e0; }
tr.warning td { background: #fff4d6; }
figure { margin: 1em 0 2em 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: .9em; color: #555; }
.muted { color: #777; }
pre { background: #f7f7f7; padding: .6em; overflow-x: auto; font-size: .85em; }
"""

_FIGURE_CAPTIONS = {
    "attitude": "Roll, pitch, yaw rate and sideslip: truth (black), measurement (grey), "
                "estimate with its 2σ band.",
    "velocities": "Longitudinal and lateral velocity; wheel speeds and rolling radii of all "
                  "four wheels (truth dashed).",
    "fx": "Longitudinal tire force of each wheel.",
    "fy": "Lateral tire force of each wheel.",
    "fz": "Normal force of each wheel.",
    "friction": "Friction in use |F|/Fz and the peak friction estimate of each wheel, with "
                "the road's true peak friction.",
    "events": "Events (bars; true events paler, black tick where the limit was crossed) over "
              "the detector's margins (positive safe, zero at the limit).",
}


def _fmt(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        v = float(v)
        if math.isnan(v):
            return "–"
        if v == 0.0:
            return "0"
        a = abs(v)
        return f"{v:.4g}" if 1e-3 <= a < 1e5 else f"{v:.3e}"
    if isinstance(v, list | tuple | np.ndarray):
        items = list(v)
        if len(items) > 8:
            return ", ".join(_fmt(x) for x in items[:8]) + f", … ({len(items)})"
        return ", ".join(_fmt(x) for x in items)
    return str(v)


def _esc(v: Any) -> str:
    return html.escape(_fmt(v))


def _is_scalar(v: Any) -> bool:
    return not isinstance(v, Mapping)


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]],
           text_cols: Container[int] = (0,), row_classes: Sequence[str] | None = None) -> str:
    """A table; columns in ``text_cols`` are left-aligned text, the others numbers."""
    out = ["<table>", "<tr>"]
    for i, h in enumerate(header):
        cls = ' class="text"' if i in text_cols else ""
        out.append(f"<th{cls}>{html.escape(str(h))}</th>")
    out.append("</tr>")
    for r, row in enumerate(rows):
        cls = f' class="{row_classes[r]}"' if row_classes and row_classes[r] else ""
        out.append(f"<tr{cls}>")
        for i, cell in enumerate(row):
            c = ' class="text"' if i in text_cols else ""
            out.append(f"<td{c}>{_esc(cell)}</td>")
        out.append("</tr>")
    out.append("</table>")
    return "".join(out)


def _flatten(d: Mapping, prefix: str = "") -> list[tuple[str, Any]]:
    rows = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            rows.extend(_flatten(v, key + " / "))
        else:
            rows.append((key, v))
    return rows


def metrics_html(metrics: Mapping[str, Any], level: int = 3) -> str:
    """Nested dicts as tables.

    A dict whose values are all dicts of scalars becomes one matrix table (rows = outer keys,
    columns = the union of inner keys); deeper nesting gets a heading per level; scalars are
    listed as key/value rows.
    """
    parts = []
    scalars = [(k, v) for k, v in metrics.items() if _is_scalar(v)]
    if scalars:
        parts.append(_table(("quantity", "value"), scalars))
    for k, v in metrics.items():
        if _is_scalar(v):
            continue
        parts.append(f"<h{level}>{html.escape(str(k))}</h{level}>")
        if v and all(isinstance(x, Mapping) and all(_is_scalar(y) for y in x.values())
                     for x in v.values()):
            cols: list[str] = []
            for x in v.values():
                cols += [c for c in x if c not in cols]
            rows = [[name] + [x.get(c) for c in cols] for name, x in v.items()]
            parts.append(_table(["", *cols], rows))
            if k == "peak_mu":
                parts.append(f'<p class="muted">{html.escape(_PEAK_MU_COLUMNS)}</p>')
        elif level < 5:
            parts.append(metrics_html(v, level + 1))
        else:
            parts.append(_table(("quantity", "value"), _flatten(v)))
    return "".join(parts)


_PEAK_MU_COLUMNS = (
    "first_utilization_t: when the tire first used 60 % of the road's friction [s]; "
    "window_s: the evaluation window, from 1 s after that to the end or a change of road "
    "[s]; time_in_band: share of the window with the estimate within 0.1 of the truth; "
    "coverage_2sigma: share with the truth inside the estimate's 2-sigma band; identified: "
    "share with the estimate flagged identified (sigma below 0.1); rmse, final_mu, "
    "final_std, final_true_mu: over the window and at its end [-].")


def _for_reading(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The metrics as a reader wants them: angles in degrees as in the figures, the event
    scores left to their own table (and the raw match indices out), units named."""
    out = {k: v for k, v in metrics.items() if k != "events"}
    quantities = {}
    for name, q in dict(metrics.get("quantities", {})).items():
        q = dict(q)
        if q.get("unit") == "rad":
            q = {k: (float(np.degrees(v)) if k in ("rmse", "max") else v)
                 for k, v in q.items()}
            q["unit"] = "deg"
        quantities[name] = q
    if quantities:
        out["quantities"] = quantities
    if "min_speed" in out:
        out["min_speed [m/s]"] = out.pop("min_speed")
    return out


def _summary_rows(log, est, vehicle_name: str | None, events) -> list[tuple[str, Any]]:
    rows: list[tuple[str, Any]] = []
    frame = log if log is not None else est
    t = np.asarray(frame["t"], dtype=float)
    rows.append(("duration [s]", float(t[-1] - t[0]) if t.size else 0.0))
    rows.append(("samples", int(t.size)))
    if t.size > 1:
        rows.append(("mean sample rate [Hz]", float((t.size - 1) / (t[-1] - t[0]))))
    if vehicle_name:
        rows.append(("vehicle", vehicle_name))
    if log is not None:
        from gripwatch.io.columns import OPTIONAL_COLUMNS, REQUIRED_COLUMNS

        present = [c for c in (*REQUIRED_COLUMNS[1:], *OPTIONAL_COLUMNS) if c in log]
        groups = []
        for c in present:
            base = c.rsplit("_", 1)[0] if c.rsplit("_", 1)[-1] in WHEEL_NAMES else c
            if base not in groups:
                groups.append(base)
        rows.append(("sensors present", ", ".join(groups) or "none"))
        rows.append(("ground truth", any(str(c).startswith("true_") for c in log.columns)))
        if "speed" in log:
            sp = np.asarray(log["speed"], dtype=float)
            rows.append(("speed range [m/s]", f"{np.nanmin(sp):.1f} – {np.nanmax(sp):.1f}"))
    if est is not None:
        rows.append(("estimate columns", len(est.columns)))
        rows.append(("estimate has uncertainties",
                     any(str(c).endswith("_std") for c in est.columns)))
    rows.append(("events", len(events)))
    return rows


def events_html(events: Sequence) -> str:
    """The events as a table (limit rows red, warning rows amber)."""
    if not events:
        return '<p class="muted">No events.</p>'
    rows, classes = [], []
    for e in events:
        t_limit = getattr(e, "t_limit", None)
        sev = getattr(e, "severity", "")
        rows.append((e.kind, e.wheel or "vehicle", sev, e.t_start, e.t_end, t_limit, e.peak,
                     e.message))
        classes.append(sev)
    header = ("kind", "wheel", "severity", "t_start [s]", "t_end [s]", "t_limit [s]",
              "peak", "message")
    return _table(header, rows, text_cols=(0, 1, 2, 7), row_classes=classes)


def scores_html(scores: Mapping) -> str:
    """The event scores of :func:`gripwatch.detection.detector.score_events` as a table."""
    header = ("kind", "true", "detected", "missed", "reported", "false alarms",
              "min lead [s]", "mean lead [s]", "unwarned limits", "vehicle lead [s]")
    rows = [(k, s["true"], s["detected"], s["missed"], s["reported"], s["false_alarms"],
             s["min_lead_time"], s["mean_lead_time"], s.get("unwarned_limits"),
             s.get("vehicle_lead_time")) for k, s in scores["by_kind"].items()]
    tot = scores["total"]
    rows.append(("total", tot["true"], tot["detected"], tot["missed"], tot["reported"],
                 tot["false_alarms"], None, None, None, None))
    note = (f'<p class="muted">A detected and a true event match when kind and wheel agree '
            f"and their intervals, each widened by {scores.get('tolerance', 0):g} s, overlap. "
            "Lead time: how long before the true utilization reached the limit the warning "
            "that was on at that moment came, per true episode; unwarned: limit crossings "
            "whose matching warnings had already ended; vehicle lead: the same for the first "
            "limit crossing of the run, with a warning on any wheel.</p>")
    return _table(header, rows) + note


def thresholds_html(thresholds=None) -> str:
    """The detector's thresholds (``None``: the packaged defaults) as a table."""
    from gripwatch.detection.thresholds import describe, load_thresholds

    th = thresholds or load_thresholds()
    rows = [(key, value, unit, doc) for key, value, unit, doc in describe(th)]
    source = f'<p class="muted">from {html.escape(th.source.name)}</p>' if th.source else ""
    return _table(("key", "value", "unit", "meaning"), rows, text_cols=(0, 2, 3)) + source


def _img(png: bytes, alt: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def render_report(log_frame, estimate_frame, events: Sequence, metrics: Mapping | None = None,
                  title: str = "gripwatch run report", vehicle_name: str | None = None,
                  thresholds=None, true_events: Sequence | None = None,
                  scores: Mapping | None = None, figures: Mapping | None = None) -> str:
    """The report as an HTML string (see :func:`write_report`)."""
    from gripwatch.report.figures import figure_png_bytes, make_figures

    events = list(events or [])
    if scores is None and true_events is not None:
        from gripwatch.detection.detector import score_events

        scores = score_events(events, true_events)
    if figures is None:
        figures = make_figures(log_frame, estimate_frame, events, thresholds, true_events)
    now = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{html.escape(title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f'<p class="muted">Written by gripwatch {_version()} on {now}. All quantities SI '
        "unless a unit says otherwise; angles in the figures in degrees.</p>",
        "<h2>Summary</h2>",
        _table(("", "value"), _summary_rows(log_frame, estimate_frame, vehicle_name, events)),
    ]
    if metrics:
        parts += ["<h2>Estimation metrics</h2>", metrics_html(_for_reading(metrics))]
    if scores is not None:
        parts += ["<h2>Event scores</h2>", scores_html(scores)]
    parts += ["<h2>Events</h2>", events_html(events)]
    parts += ["<h3>Detector thresholds</h3>", thresholds_html(thresholds)]
    if true_events is not None:
        parts += ["<h3>True events (from the log's ground truth)</h3>",
                  events_html(list(true_events))]
    parts.append("<h2>Figures</h2>")
    for name, fig in figures.items():
        caption = _FIGURE_CAPTIONS.get(name, name)
        png = bytes(fig) if isinstance(fig, (bytes, bytearray)) else figure_png_bytes(fig)
        parts.append(f'<figure id="fig-{html.escape(name)}">'
                     f"{_img(png, name)}"
                     f"<figcaption>{html.escape(caption)}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)


def _version() -> str:
    try:
        from gripwatch import __version__

        return __version__
    except ImportError:  # pragma: no cover
        return ""


def write_report(log_frame, estimate_frame, events: Sequence, out_path: str | Path,
                 metrics: Mapping | None = None, title: str = "gripwatch run report", *,
                 vehicle_name: str | None = None, thresholds=None,
                 true_events: Sequence | None = None, scores: Mapping | None = None,
                 figures: Mapping | None = None) -> Path:
    """Write one self-contained HTML report, atomically; returns its path.

    ``log_frame``: the sensor log (may be None; truth columns are used when present);
    ``estimate_frame``: the estimate log; ``events``: detector events; ``metrics``: nested
    dicts of estimation metrics given by the caller, shown as tables; ``true_events`` (e.g.
    :func:`gripwatch.detection.detector.true_events` of a simulated log) adds the true events
    and, unless ``scores`` is given, their scores; ``figures``: name -> Figure (or the PNG
    bytes of one already rendered) to use instead of
    :func:`gripwatch.report.figures.make_figures`.
    """
    from gripwatch.io import atomic_output

    text = render_report(log_frame, estimate_frame, events, metrics, title, vehicle_name,
                         thresholds, true_events, scores, figures)
    out_path = Path(out_path)
    with atomic_output(out_path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return out_path
