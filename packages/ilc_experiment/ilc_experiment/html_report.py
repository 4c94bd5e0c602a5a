"""``report.html``: the experiment in one self-contained file (no network, no external assets).

Sections: the scenario and its true-plant mismatch, the oracle, the per-iteration table, the
motion (animation of iteration 0 beside the last iteration, and the filmstrip), the convergence
and torque plots, the identified parameters when the summary has them
(``summary.json["identified_parameters"]``, a mapping name -> value, e.g. from a hybrid mode) and
every scenario parameter. Images are embedded as base64 ``data:`` URIs; the style sheet is
inline. Pure Python (no ROS).
"""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ilc_experiment.render import MotionVideo
from ilc_experiment.summary import ExperimentSummary

MIME = {".png": "image/png", ".webp": "image/webp", ".gif": "image/gif"}
IDENTIFIED_KEY = "identified_parameters"

#: Table columns: (summary key, heading, format of the value).
COLUMNS = (
    ("iteration", "iter", "{:d}"),
    ("duration_s", "T [s]", "{:.4f}"),
    ("rms_tracking_error_rad", "rms e [rad]", "{:.3e}"),
    ("max_tracking_error_rad", "max e [rad]", "{:.3e}"),
    ("max_torque_ratio", "max tau/lim", "{:.3f}"),
    ("saturated_fraction", "sat [%]", "pct"),
    ("dtau_norm", "|dtau| [N m]", "{:.3f}"),
    ("alpha_norm", "|alpha| [N m]", "{:.3f}"),
    ("plan_time_s", "plan [ms]", "ms"),
)

STYLE = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:24px;color:#1b1b1b;
background:#fff;max-width:1400px}
h1{font-size:1.5em;margin-bottom:4px}h2{font-size:1.15em;margin-top:28px;
border-bottom:1px solid #ccc;padding-bottom:3px}
table{border-collapse:collapse;font-size:14px;margin:6px 0}
th,td{border:1px solid #bbb;padding:3px 9px;text-align:right}
th{background:#e8eef6}td.name,th.name{text-align:left}
tr.oracle td{background:#fff6d5;font-weight:600}
td.bad{background:#f8d0d0}td.good{background:#d6f0d8}
.note{color:#6a4b00;background:#fff6d5;padding:6px 10px;border-left:4px solid #e0a800}
.meta{color:#555}img{max-width:100%;border:1px solid #ddd}
details{margin-top:8px}code{font-size:13px}
"""


def data_uri(path: Path) -> str:
    """``data:`` URI of an image file."""
    p = Path(path)
    mime = MIME.get(p.suffix.lower(), "application/octet-stream")
    return f"data:{mime};base64,{base64.b64encode(p.read_bytes()).decode('ascii')}"


def _fmt(value: Any, fmt: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    if fmt == "pct":
        return f"{100.0 * value:.2f}"
    if fmt == "ms":
        return f"{1e3 * value:.1f}"
    return fmt.format(value)


def _value(v: Any) -> str:
    if isinstance(v, list | tuple):
        return ", ".join(_value(x) for x in v)
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def iteration_table(summary: ExperimentSummary) -> str:
    """The per-iteration table (columns :data:`COLUMNS`), the oracle as its last row; torque
    ratios above 1 marked bad, at or below 1 good."""
    head = "".join(f"<th>{html.escape(h)}</th>" for _, h, _ in COLUMNS)
    rows = []
    for rec in summary.to_json()["iterations"]:
        cells = []
        for key, _, fmt in COLUMNS:
            v = rec.get(key)
            cls = ""
            if key == "max_torque_ratio" and isinstance(v, float) and math.isfinite(v):
                cls = " class='bad'" if v > 1.0 else " class='good'"
            cells.append(f"<td{cls}>{_fmt(v, fmt)}</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    if summary.oracle:
        o = summary.oracle
        rows.append(f"<tr class='oracle'><td>oracle</td><td>{_fmt(o.duration_s, '{:.4f}')}</td>"
                    f"<td colspan='2'></td><td>{_fmt(o.max_torque_ratio, '{:.3f}')}</td>"
                    f"<td colspan='{len(COLUMNS) - 5}'></td></tr>")
    return (f"<table id='iterations'><thead><tr>{head}</tr></thead><tbody>"
            + "".join(rows) + "</tbody></table>")


def mapping_table(values: Mapping[str, Any], table_id: str) -> str:
    """Two-column table name | value."""
    rows = "".join(f"<tr><td class='name'><code>{html.escape(str(k))}</code></td>"
                   f"<td class='name'>{html.escape(_value(v))}</td></tr>"
                   for k, v in values.items())
    return (f"<table id='{table_id}'><thead><tr><th class='name'>parameter</th>"
            f"<th class='name'>value</th></tr></thead><tbody>{rows}</tbody></table>")


def _image(path: Path | None, alt: str, element_id: str) -> str:
    if path is None or not Path(path).is_file():
        return ""
    return f"<p><img id='{element_id}' alt='{html.escape(alt)}' src='{data_uri(path)}'></p>"


def motion_section(video: MotionVideo | None) -> str:
    """The animation, the filmstrip and how they were rendered (or why not)."""
    if video is None:
        return "<p class='note' id='motion-note'>motion not rendered (--no-video)</p>"
    parts = []
    if video.ok:
        parts.append("<p class='meta'>Iteration 0 (left) beside the last iteration (right), "
                     "same camera, same clock. Bars: each joint's commanded torque / effort "
                     "limit (the black marks are the limit); green below 90 %, orange up to "
                     "the limit, red while the joint saturates.</p>")
        parts.append(_image(video.animation, "animation: iteration 0 beside the last iteration",
                            "motion"))
        parts.append(f"<p class='meta'>{video.frames} frames at {video.fps:.3g} frames/s, "
                     f"{video.width}x{video.height} px, rendered offscreen by MuJoCo "
                     f"({html.escape(video.backend)}) in {video.seconds:.1f} s of wall time.</p>")
        parts.append("<h3>Filmstrip</h3>")
        parts.append(_image(video.filmstrip, "filmstrip", "filmstrip"))
    if video.note:
        parts.append(f"<p class='note' id='motion-note'>{html.escape(video.note)}</p>")
    return "".join(parts)


def mismatch_params(scenario: Mapping[str, Any]) -> dict[str, Any]:
    """The true-plant mismatch: every ``plant.*`` parameter of the scenario."""
    return {k: v for k, v in sorted(scenario.items()) if k.startswith("plant.")}


def build_html(summary: ExperimentSummary, video: MotionVideo | None,
               plots: Mapping[str, Path], identified: Mapping[str, Any] | None = None) -> str:
    """The report page (see module docstring); ``plots`` maps a caption to a PNG file."""
    sc = summary.scenario
    name = html.escape(str(sc.get("scenario.name", "unnamed")))
    robot = html.escape(str(sc.get("robot.description", "?")))
    body = [f"<h1>ILC time-optimal experiment: {name}</h1>",
            f"<p class='meta'>robot <b>{robot}</b>, mode {html.escape(summary.mode)}, "
            f"{len(summary.iterations)} iteration(s); stopped: "
            f"{html.escape(summary.stop_reason or 'n/a')}"
            f"{'; converged' if summary.converged else ''}</p>"]
    body.append("<h2>Scenario: the plant the model does not know</h2>")
    mm = mismatch_params(sc)
    body.append(mapping_table(mm, "mismatch") if mm else
                "<p class='note'>no scenario parameters recorded: mismatch unknown</p>")
    body.append("<h2>Oracle</h2>")
    if summary.oracle:
        o = summary.oracle
        body.append(f"<p id='oracle'>Planner given the true plant's model: T* = "
                    f"<b>{_fmt(o.duration_s, '{:.4f}')} s</b>, max torque / limit on the plant "
                    f"{_fmt(o.max_torque_ratio, '{:.3f}')}. No learning can be faster.</p>")
    else:
        body.append("<p class='note' id='oracle'>oracle not computed</p>")
    body.append("<h2>Iterations</h2>")
    body.append(iteration_table(summary))
    if identified:
        body.append("<h2>Identified parameters</h2>")
        body.append(mapping_table(identified, "identified"))
    body.append("<h2>Motion</h2>")
    body.append(motion_section(video))
    for caption, path in plots.items():
        if Path(path).is_file():
            body.append(f"<h2>{html.escape(caption)}</h2>")
            body.append(_image(path, caption, Path(path).stem))
    body.append("<details><summary>All scenario parameters</summary>")
    body.append(mapping_table(dict(sorted(sc.items())), "scenario"))
    body.append("</details>")
    return ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
            f"<title>ILC report: {name}</title><style>{STYLE}</style></head><body>"
            + "\n".join(body) + "</body></html>\n")


def write_html_report(out_dir: Path, summary: ExperimentSummary, video: MotionVideo | None
                      ) -> Path:
    """Write ``out_dir/report.html`` from the summary, the video and the PNGs beside it."""
    out_dir = Path(out_dir)
    plots = {"Convergence": out_dir / "convergence.png",
             "Torque against the limit": out_dir / "torque.png"}
    written = out_dir / "summary.json"
    identified = json.loads(written.read_text()).get(IDENTIFIED_KEY) if written.is_file() \
        else None
    page = build_html(summary, video, plots, identified)
    path = out_dir / "report.html"
    path.write_text(page)
    return path
