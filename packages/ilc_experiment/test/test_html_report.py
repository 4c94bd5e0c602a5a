"""report.html content (issue 15 item 1) from a summary: the mismatch, the oracle, the table,
identified parameters when the summary has them, and the motion section with and without a
video (the rendered case is in test_render.py and tests/test_report_browser.py)."""

from __future__ import annotations

import base64
import json

from ilc_experiment.html_report import IDENTIFIED_KEY, write_html_report
from ilc_experiment.render import MotionVideo
from ilc_experiment.stop_decision import StopDecision, StopKind
from ilc_experiment.summary import ExperimentSummary, IterationRecord, OracleRecord
from PIL import Image


def _summary() -> ExperimentSummary:
    recs = [IterationRecord(iteration=i, duration_s=1.0 + 0.1 * i,
                            rms_tracking_error_rad=0.1 / (i + 1), max_tracking_error_rad=0.2,
                            max_torque_ratio=r, saturated_fraction=0.1, dtau_norm=3.0,
                            alpha_norm=2.0, plan_time_s=0.02)
            for i, r in enumerate((2.5, 0.97))]
    return ExperimentSummary(iterations=recs, oracle=OracleRecord(1.2345, 0.98),
                             scenario={"scenario.name": "s<1>", "robot.description": "planar2",
                                       "plant.payload_mass": 2.0, "plant.damping": [0.5, 0.25],
                                       "learner.gamma3": 10.0}, mode="offline",
                             stop=StopDecision(StopKind.ITERATION_LIMIT, "iteration limit"))


def test_report_without_video_says_why_and_holds_the_figures(tmp_path):
    s = _summary()
    s.write(tmp_path)
    page = write_html_report(tmp_path, s, None).read_text()
    assert "motion not rendered (--no-video)" in page and "id='motion'" not in page
    assert "s&lt;1&gt;" in page and "s<1>" not in page  # escaped
    mismatch = page[page.index("id='mismatch'"):page.index("</table>", page.index("id='mismatch'"))]
    assert "plant.payload_mass" in mismatch and "0.5, 0.25" in mismatch
    assert "learner.gamma3" not in mismatch
    table = page[page.index("id='iterations'"):]
    table = table[:table.index("</table>")]
    assert table.count("<tr>") == 1 + 2 and "class='oracle'" in table
    assert "<td class='bad'>2.500</td>" in table and "<td class='good'>0.970</td>" in table
    assert "1.2345" in page and "Identified parameters" not in page


def test_report_with_a_note_and_identified_parameters(tmp_path):
    s = _summary()
    s.write(tmp_path)
    raw = json.loads((tmp_path / "summary.json").read_text())
    raw[IDENTIFIED_KEY] = {"payload_mass_kg": 1.98}
    (tmp_path / "summary.json").write_text(json.dumps(raw))
    Image.new("RGB", (40, 30), (10, 200, 10)).save(tmp_path / "convergence.png")
    note = "motion not rendered, no usable offscreen GL backend: egl: ..."
    page = write_html_report(tmp_path, s, MotionVideo(note=note)).read_text()
    assert note.replace("...", "") in page and "id='motion'" not in page
    assert "Identified parameters" in page and "payload_mass_kg" in page and "1.98" in page
    uri = page[page.index("src='data:image/png;base64,") + 27:]
    png = base64.b64decode(uri[:uri.index("'")])
    assert png == (tmp_path / "convergence.png").read_bytes()
    assert "<h2>Convergence</h2>" in page
    assert "Torque against the limit" not in page  # an absent plot is left out
