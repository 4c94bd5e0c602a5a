"""``DIR/sweep.html``: the study on one self-contained page (plots as base64 PNG ``data:`` URIs).

Per mode: the fraction of cases feasible (no saturated sample, torque ratio <= 1) and within
0.5 % of T* (and feasible) at each iteration, cumulative; T/T* and the max torque ratio per
iteration (box plots over the cases); the failures with their errors; the progress (done,
running, failed, ETA) while the sweep goes, the page then reloading itself every 10 s.
"""

from __future__ import annotations

import base64
import html
import io
import math
import statistics
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

SWEEP_HTML = "sweep.html"
#: |T/T* - 1| counted as converged.
WITHIN = 0.005


@dataclass(frozen=True)
class Progress:
    total: int
    done: int
    failed: int
    running: int
    eta_s: float | None
    finished: bool

    def line(self) -> str:
        eta = "-" if self.eta_s is None else f"{self.eta_s:.0f} s"
        return (f"{self.done + self.failed}/{self.total} cases: done {self.done}, failed "
                f"{self.failed}, running {self.running}, "
                f"pending {self.total - self.done - self.failed - self.running}, ETA {eta}")


def feasible(row: dict[str, Any]) -> bool:
    return row["saturated_fraction"] == 0.0 and row["max_torque_ratio"] <= 1.0


def within(row: dict[str, Any]) -> bool:
    e = row.get("duration_error", float("nan"))
    return feasible(row) and math.isfinite(e) and abs(e) <= WITHIN


def first_iteration(rows: list[dict[str, Any]], test) -> int | None:
    """First iteration of a case's rows (sorted) passing ``test`` (None: none)."""
    return next((r["iteration"] for r in rows if test(r)), None)


def by_case(rows: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        if r.get("status") == "ok":
            out[r["case_id"]].append(r)
    return {k: sorted(v, key=lambda r: r["iteration"]) for k, v in out.items()}


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def plot_reach(cases: dict[str, list[dict[str, Any]]]) -> str:
    modes = sorted({rs[0]["mode"] for rs in cases.values()})
    n_it = max((rs[0]["iterations"] for rs in cases.values()), default=1)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5), sharey=True)
    for ax, (title, test) in zip(axes, (("feasible", feasible),
                                        (f"within {WITHIN:.1%} of T*", within))):
        for mode in modes:
            cs = [rs for rs in cases.values() if rs[0]["mode"] == mode]
            firsts = [first_iteration(rs, test) for rs in cs]
            frac = [sum(1 for f in firsts if f is not None and f <= i) / len(cs)
                    for i in range(n_it)]
            ax.plot(range(n_it), frac, marker="o", label=f"{mode} ({len(cs)})")
        ax.set_title(f"cases {title} by iteration")
        ax.set_xticks(range(n_it))
        ax.set_xlabel("iteration")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("fraction of cases")
    axes[1].legend()
    return _png(fig)


def plot_boxes(cases: dict[str, list[dict[str, Any]]], key: str, label: str,
               transform=lambda v: v) -> str:
    modes = sorted({rs[0]["mode"] for rs in cases.values()})
    n_it = max((rs[0]["iterations"] for rs in cases.values()), default=1)
    fig, ax = plt.subplots(figsize=(10, 3.5))
    width = 0.8 / max(len(modes), 1)
    for m, mode in enumerate(modes):
        data, pos = [], []
        for i in range(n_it):
            vals = [transform(r[key]) for rs in cases.values() if rs[0]["mode"] == mode
                    for r in rs if r["iteration"] == i and math.isfinite(r[key])]
            if vals:
                data.append(vals)
                pos.append(i + (m - (len(modes) - 1) / 2) * width)
        if data:
            bp = ax.boxplot(data, positions=pos, widths=width * 0.9, patch_artist=True,
                            manage_ticks=False)
            color = f"C{m}"
            for b in bp["boxes"]:
                b.set_facecolor(color)
                b.set_alpha(0.5)
            ax.plot([], [], color=color, lw=6, alpha=0.5, label=mode)
    ax.set_xticks(range(n_it))
    ax.set_xlabel("iteration")
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)
    ax.legend()
    return _png(fig)


def summary_table(cases: dict[str, list[dict[str, Any]]]) -> str:
    modes = sorted({rs[0]["mode"] for rs in cases.values()})
    lines = ["<table id='modes'><tr><th>mode</th><th>cases</th><th>median iterations to "
             "feasible</th><th>median iterations to within 0.5 %</th><th>never within "
             "0.5 %</th></tr>"]
    for mode in modes:
        cs = [rs for rs in cases.values() if rs[0]["mode"] == mode]
        f = sorted(x for x in (first_iteration(rs, feasible) for rs in cs) if x is not None)
        w = sorted(x for x in (first_iteration(rs, within) for rs in cs) if x is not None)

        def med(v: list[int]) -> str:
            return "-" if not v else f"{statistics.median(v):g}"

        lines.append(f"<tr><td>{html.escape(mode)}</td><td>{len(cs)}</td><td>{med(f)}</td>"
                     f"<td>{med(w)}</td><td>{len(cs) - len(w)}</td></tr>")
    lines.append("</table>")
    return "\n".join(lines)


def failures_table(rows: list[dict[str, Any]]) -> str:
    failed = [r for r in rows if r.get("status") == "failed"]
    if not failed:
        return "<p id='failures'>No case failed.</p>"
    out = ["<table id='failures'><tr><th>case</th><th>scenario</th><th>path</th><th>mode</th>"
           "<th>error</th></tr>"]
    for r in failed:
        out.append("<tr>" + "".join(f"<td>{html.escape(str(r.get(k, '')))}</td>" for k in
                                    ("case_id", "scenario", "path_id", "mode", "error"))
                   + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def build_html(name: str, rows: list[dict[str, Any]], progress: Progress,
               spec_text: str) -> str:
    cases = by_case(rows)
    refresh = "" if progress.finished else "<meta http-equiv='refresh' content='10'>"
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'>{refresh}"
             f"<title>sweep {html.escape(name)}</title><style>body{{font-family:sans-serif;"
             "max-width:1100px;margin:auto}table{border-collapse:collapse}td,th{border:1px "
             "solid #ccc;padding:2px 6px;font-size:13px}pre{background:#f4f4f4;padding:6px}"
             "</style></head><body>",
             f"<h1>Sweep {html.escape(name)}</h1>",
             f"<p id='progress'>{'finished' if progress.finished else 'running'}: "
             f"{html.escape(progress.line())}</p>"]
    if cases:
        parts += ["<h2>Per mode</h2>", summary_table(cases),
                  "<h2>Iterations to feasible and to T*</h2>",
                  f"<img alt='reach' src='{plot_reach(cases)}'>",
                  "<h2>T / T*</h2>",
                  f"<img alt='duration ratio' src='"
                  f"{plot_boxes(cases, 'duration_error', 'T / T*', lambda v: 1.0 + v)}'>",
                  "<h2>Max torque ratio</h2>",
                  f"<img alt='torque ratio' src='"
                  f"{plot_boxes(cases, 'max_torque_ratio', 'max |tau| / limit')}'>"]
    parts += ["<h2>Failures</h2>", failures_table(rows),
              "<h2>Spec</h2>", f"<pre>{html.escape(spec_text)}</pre>", "</body></html>"]
    return "\n".join(parts)


def write_html(out: Path, name: str, rows: list[dict[str, Any]], progress: Progress,
               spec_text: str) -> Path:
    f = Path(out) / SWEEP_HTML
    tmp = f.with_suffix(".tmp")
    tmp.write_text(build_html(name, rows, progress, spec_text))
    tmp.replace(f)
    return f
