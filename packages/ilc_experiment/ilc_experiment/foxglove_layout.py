"""A Foxglove layout for the recorded runs (``run_XXX.mcap``), made for one robot.

Four tabs, on the topics the recorder writes:

* **Robot**: a 3D panel with the arm (the URDF of ``/robot_description`` on the measured link
  poses of ``/tf``), the reference's ghost (the same URDF on the ``reference/`` frames,
  translucent) and the reference's tool path (``/ilc/tool_path``), beside the tracking error and
  the reference and measured positions per joint;
* **Torque**: per joint, the applied torque (``/joint_states`` effort) and the feed-forward
  torque of the reference at the same time, against +-limit, over the time since the run's
  reference start;
* **Correction alpha**: the latest ``/ilc/model_correction`` alpha(s) of every joint along the
  path coordinate s;
* **Diagnostics**: the figures the nodes report on ``/diagnostics`` per iteration, plus the
  Diagnostics summary and the raw messages.

The 3D panel looks transforms up as they come (no preloading): the link poses are stamped in the
joint states' time, the recording's log times are the recorder's clock. Three Foxglove user
scripts (TypeScript, stored in the layout) do the joining: ``ilc_torque``
interpolates the reference (linearly; the controller interpolates positions quintically, which
the plot does not need) at each joint state's stamp, ``ilc_alpha`` splits the correction's
row-major alpha into one array per joint (and reads the older recordings' table), ``ilc_metrics``
parses the diagnostic values to numbers. The effort limits are written into ``ilc_torque``: the
layout belongs to one robot.
``python -m ilc_experiment.foxglove_layout OUT.json [--robot NAME]`` writes it; the runner
writes ``OUT/foxglove_layout.json`` for its scenario's robot.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from ilc_recording.robot_channels import DESCRIPTION_TOPIC, TOOL_PATH_TOPIC
from ilc_recording.robot_view import REFERENCE_PREFIX

# The figures each node reports (one place: the collector that reads them).
from ilc_ros_common.diagnostics_contract import STATUS_FIGURES as DIAGNOSTIC_FIELDS
from ilc_ros_common.topics import (
    CORRECTION_TOPIC,
    DIAGNOSTICS_TOPIC,
    JOINT_STATES_TOPIC,
    TRAJECTORY_TOPIC,
)


def _absolute(topic: str) -> str:
    """The topic as recorded (the nodes' relative names resolve to ``/name``)."""
    return topic if topic.startswith("/") else "/" + topic


TRAJECTORY = _absolute(TRAJECTORY_TOPIC)
JOINT_STATES = _absolute(JOINT_STATES_TOPIC)
CORRECTION = _absolute(CORRECTION_TOPIC)
DIAGNOSTICS = _absolute(DIAGNOSTICS_TOPIC)
#: Topics the layout reads (all of them written by the recorder).
TOPICS = (TRAJECTORY, JOINT_STATES, CORRECTION, DIAGNOSTICS, DESCRIPTION_TOPIC, "/tf",
          "/tf_static", TOOL_PATH_TOPIC)
#: Colours of the measured arm, the reference's ghost (translucent) and the tool path.
ARM_COLOR, GHOST_COLOR, PATH_COLOR = "#b0b4bcff", "#2196f366", "#ff9800ff"
TORQUE_OUT = "/studio_script/ilc_torque"
ALPHA_OUT = "/studio_script/ilc_alpha"
METRICS_OUT = "/studio_script/ilc_metrics"

_TORQUE_SCRIPT = """\
import { Input } from "./types";

// Joins each joint state with the reference at the same time (s since the reference's
// header.stamp): applied vs feed-forward torque (N m) against the limits, tracking error (rad).
type Output = {
  t: number;
  applied: number[];
  feedforward: number[];
  limit: number[];
  neg_limit: number[];
  reference: number[];
  measured: number[];
  tracking_error: number[];
};

export const inputs = ["__TRAJECTORY__", "__JOINT_STATES__"];
export const output = "__TORQUE_OUT__";

// Joints and effort limits (N m) of the robot this layout was made for.
const JOINTS: string[] = __JOINTS__;
const LIMITS: number[] = __LIMITS__;

let start = 0;
let names: string[] = [];
let times: number[] = [];
let points: any[] = [];

function seconds(t: any): number {
  return t.sec + (t.nsec ?? t.nanosec ?? 0) * 1e-9;
}

// Index of the last reference point at or before t (the first one before the start).
function lastAtOrBefore(t: number): number {
  let lo = 0;
  let hi = times.length - 1;
  if (t >= times[hi]) {
    return hi;
  }
  while (hi - lo > 1) {
    const mid = (lo + hi) >> 1;
    if (times[mid] <= t) {
      lo = mid;
    } else {
      hi = mid;
    }
  }
  return lo;
}

export default function script(
  event: Input<"__TRAJECTORY__"> | Input<"__JOINT_STATES__">,
): Output | undefined {
  const msg: any = event.message;
  if (event.topic === "__TRAJECTORY__") {
    start = seconds(msg.header.stamp);
    names = Array.from(msg.joint_names);
    points = Array.from(msg.points);
    times = points.map((p: any) => seconds(p.time_from_start));
    return undefined;
  }
  if (points.length === 0) {
    return undefined;
  }
  const t = seconds(msg.header.stamp) - start;
  const k = lastAtOrBefore(t);
  const k1 = Math.min(k + 1, points.length - 1);
  const span = times[k1] - times[k];
  const w = span > 0 ? Math.min(Math.max((t - times[k]) / span, 0), 1) : 0;
  const out: Output = {
    t, applied: [], feedforward: [], limit: LIMITS, neg_limit: LIMITS.map((v) => -v),
    reference: [], measured: [], tracking_error: [],
  };
  const stateNames: string[] = Array.from(msg.name);
  for (let j = 0; j < JOINTS.length; j++) {
    const r = names.indexOf(JOINTS[j]);
    const m = stateNames.indexOf(JOINTS[j]);
    const lerp = (a: any, b: any) => (r < 0 || a.length <= r ? NaN : a[r] + w * (b[r] - a[r]));
    const q = m < 0 ? NaN : msg.position[m];
    const qr = lerp(points[k].positions, points[k1].positions);
    out.applied.push(m < 0 || msg.effort.length <= m ? NaN : msg.effort[m]);
    out.feedforward.push(lerp(points[k].effort, points[k1].effort));
    out.reference.push(qr);
    out.measured.push(q);
    out.tracking_error.push(qr - q);
  }
  return out;
}
"""

_ALPHA_SCRIPT = """\
import { Input } from "./types";

// Splits the model correction's alpha (ilc_interfaces/msg/ModelCorrection: row-major M x n over
// joint_names, N m, at the path coordinates s) into one alpha array per joint. Older recordings
// hold a std_msgs/Float64MultiArray table [s, alpha_1, ..., alpha_n] per row instead (columns
// labelled in layout.dim[1], iteration = layout.data_offset): read as well.
type Output = {
  iteration: number;
  s: number[];
__ALPHA_FIELDS__
};

export const inputs = ["__CORRECTION__"];
export const output = "__ALPHA_OUT__";

const JOINTS: string[] = __JOINTS__;

export default function script(event: Input<"__CORRECTION__">): Output | undefined {
  const msg: any = event.message;
  let names: string[], data: any, iteration: number, cols: number, first: number;
  let s: number[] = [];
  if (msg.layout !== undefined) {  // the older two-topic form
    const dims: any[] = Array.from(msg.layout.dim);
    if (dims.length !== 2) {
      return undefined;
    }
    names = String(dims[1].label).split(",").slice(1);
    cols = dims[1].size;
    first = 1;
    data = msg.data;
    iteration = msg.layout.data_offset;
    for (let i = 0; i < dims[0].size; i++) {
      s.push(data[i * cols]);
    }
  } else {
    names = Array.from(msg.joint_names);
    cols = names.length;
    first = 0;
    data = msg.alpha;
    iteration = msg.iteration;
    s = Array.from(msg.s);
  }
  const alpha: number[][] = JOINTS.map(() => []);
  for (let i = 0; i < s.length; i++) {
    for (let j = 0; j < JOINTS.length; j++) {
      const c = names.indexOf(JOINTS[j]);
      alpha[j].push(c >= 0 ? data[i * cols + first + c] : NaN);
    }
  }
  return { iteration, s, __ALPHA_RETURN__ };
}
"""

_METRICS_SCRIPT = """\
import { Input } from "./types";

// The figures of the nodes' reports (DiagnosticStatus values, strings) as numbers; NaN for the
// figures a message does not hold.
type Output = {
  iteration: number;
__METRIC_FIELDS__
};

export const inputs = ["__DIAGNOSTICS__"];
export const output = "__METRICS_OUT__";

const SOURCES: string[] = __SOURCES__;

export default function script(event: Input<"__DIAGNOSTICS__">): Output | undefined {
  const out: any = { iteration: NaN, __METRIC_NAN__ };
  let found = false;
  for (const st of Array.from((event.message as any).status) as any[]) {
    if (!SOURCES.includes(st.name)) {
      continue;
    }
    for (const kv of Array.from(st.values) as any[]) {
      if (kv.key in out) {
        out[kv.key] = parseFloat(kv.value);
        found = true;
      }
    }
  }
  return found ? (out as Output) : undefined;
}
"""


def _fill(template: str, **values: str) -> str:
    for k, v in values.items():
        template = template.replace(f"__{k}__", v)
    return template


def _metric_names() -> list[str]:
    return [f for fields in DIAGNOSTIC_FIELDS.values() for f in fields]


def user_scripts(joint_names: tuple[str, ...], effort_limits: np.ndarray) -> dict[str, str]:
    """TypeScript source of the three user scripts, by name."""
    joints = json.dumps(list(joint_names))
    limits = json.dumps([float(v) for v in effort_limits])
    n = len(joint_names)
    metrics = _metric_names()
    return {
        "ilc_torque": _fill(_TORQUE_SCRIPT, TRAJECTORY=TRAJECTORY, JOINT_STATES=JOINT_STATES,
                            TORQUE_OUT=TORQUE_OUT, JOINTS=joints, LIMITS=limits),
        "ilc_alpha": _fill(_ALPHA_SCRIPT, CORRECTION=CORRECTION, ALPHA_OUT=ALPHA_OUT,
                           JOINTS=joints,
                           ALPHA_FIELDS="\n".join(f"  j{j}: number[];" for j in range(n)),
                           ALPHA_RETURN=", ".join(f"j{j}: alpha[{j}]" for j in range(n))),
        "ilc_metrics": _fill(_METRICS_SCRIPT, DIAGNOSTICS=DIAGNOSTICS, METRICS_OUT=METRICS_OUT,
                             SOURCES=json.dumps(sorted(DIAGNOSTIC_FIELDS)),
                             METRIC_FIELDS="\n".join(f"  {f}: number;" for f in metrics),
                             METRIC_NAN=", ".join(f"{f}: NaN" for f in metrics)),
    }


def _series(value: str, label: str, color: str | None = None, line: bool = True
            ) -> dict[str, Any]:
    s: dict[str, Any] = {"value": value, "enabled": True, "timestampMethod": "receiveTime",
                         "label": label, "showLine": line}
    if color:
        s["color"] = color
    return s


def _plot(title: str, paths: list[dict[str, Any]], x_path: str | None = None,
          current: bool = False) -> dict[str, Any]:
    cfg: dict[str, Any] = {"title": title, "paths": paths, "showLegend": True,
                           "legendDisplay": "top", "showXAxisLabels": True,
                           "showYAxisLabels": True, "isSynced": True,
                           "xAxisVal": "timestamp"}
    if x_path:
        cfg["xAxisVal"] = "currentCustom" if current else "custom"
        cfg["xAxisPath"] = {"value": x_path, "enabled": True}
    return cfg


def _urdf_layer(label: str, prefix: str, color: str, order: int) -> dict[str, Any]:
    """A 3D panel layer drawing the URDF of ``/robot_description`` on the ``prefix`` frames."""
    return {"layerId": "foxglove.Urdf", "instanceId": label, "label": label, "visible": True,
            "sourceType": "topic", "topic": DESCRIPTION_TOPIC, "url": "", "filePath": "",
            "parameter": "", "framePrefix": prefix, "displayMode": "visual",
            "fallbackColor": color, "showAxis": False, "showOutlines": True, "order": order}


def robot_panel() -> dict[str, Any]:
    """The 3D panel: the measured arm, the reference's ghost and the reference's tool path."""
    return {
        "cameraState": {"perspective": True, "distance": 2.5, "phi": 60.0, "thetaOffset": 45.0,
                        "target": [0, 0, 0], "targetOffset": [0, 0, 0],
                        "targetOrientation": [0, 0, 0, 1], "fovy": 45, "near": 0.01,
                        "far": 100},
        "followMode": "follow-pose",
        "scene": {"transforms": {"showLabel": False, "axisScale": 0.2,
                                 "enablePreloading": False}},
        "transforms": {},
        "topics": {TOOL_PATH_TOPIC: {"visible": True, "lineWidth": 0.006,
                                     "gradient": [PATH_COLOR, PATH_COLOR]}},
        "layers": {
            "grid": {"layerId": "foxglove.Grid", "instanceId": "grid", "label": "Grid",
                     "visible": True, "size": 2, "divisions": 20, "lineWidth": 1,
                     "color": "#248eff40", "position": [0, 0, 0], "rotation": [0, 0, 0],
                     "order": 0},
            "arm": _urdf_layer("measured arm", "", ARM_COLOR, 1),
            "ghost": _urdf_layer("reference (ghost)", REFERENCE_PREFIX, GHOST_COLOR, 2),
        },
        "imageMode": {},
    }


def _stack(ids: list[str], direction: str = "column") -> Any:
    """Mosaic tree of panels stacked evenly."""
    if len(ids) == 1:
        return ids[0]
    half = len(ids) // 2
    return {"first": _stack(ids[:half], direction), "second": _stack(ids[half:], direction),
            "direction": direction, "splitPercentage": 100.0 * half / len(ids)}


def foxglove_layout(joint_names: tuple[str, ...], effort_limits: np.ndarray) -> dict[str, Any]:
    """The layout (Foxglove's layout JSON: ``configById``, ``layout``, ``userNodes``...)."""
    limits = np.asarray(effort_limits, dtype=float)
    if limits.shape != (len(joint_names),) or not np.all(limits > 0):
        raise ValueError(f"need {len(joint_names)} positive effort limits, got "
                         f"{limits.tolist()}")
    cfg: dict[str, Any] = {}
    t = f"{TORQUE_OUT}.t"
    torque_ids = []
    for j, name in enumerate(joint_names):
        pid = f"Plot!torque{j}"
        cfg[pid] = _plot(f"{name}: torque [N m] vs time since the reference start [s] "
                         f"(limit {limits[j]:g})", [
                             _series(f"{TORQUE_OUT}.applied[{j}]", "applied", "#2ca02c"),
                             _series(f"{TORQUE_OUT}.feedforward[{j}]", "feed-forward",
                                     "#1f77b4"),
                             _series(f"{TORQUE_OUT}.limit[{j}]", "+limit", "#d62728"),
                             _series(f"{TORQUE_OUT}.neg_limit[{j}]", "-limit", "#d62728")], t)
        torque_ids.append(pid)
    cfg["Plot!tracking"] = _plot("tracking error: reference - measured [rad]", [
        _series(f"{TORQUE_OUT}.tracking_error[{j}]", name)
        for j, name in enumerate(joint_names)], t)
    cfg["Plot!reference"] = _plot("reference (solid) and measured position [rad]", [
        s for j, name in enumerate(joint_names)
        for s in (_series(f"{TORQUE_OUT}.reference[{j}]", f"{name} reference"),
                  _series(f"{TORQUE_OUT}.measured[{j}]", f"{name} measured"))], t)
    cfg["Plot!alpha"] = _plot("model correction alpha(s) [N m] along the path s (latest)", [
        _series(f"{ALPHA_OUT}.j{j}[:]", name) for j, name in enumerate(joint_names)],
        f"{ALPHA_OUT}.s[:]", current=True)
    diag_ids = []
    for k, (source, fields) in enumerate(sorted(DIAGNOSTIC_FIELDS.items())):
        pid = f"Plot!diagnostics{k}"
        cfg[pid] = _plot(f"{source} per iteration", [
            _series(f"{METRICS_OUT}.{f}", f, line=False) for f in fields],
            f"{METRICS_OUT}.iteration")
        diag_ids.append(pid)
    cfg["DiagnosticSummary!summary"] = {"topicToRender": DIAGNOSTICS, "minLevel": 0,
                                        "pinnedIds": [], "hardwareIdFilter": "",
                                        "sortByLevel": True}
    cfg["RawMessages!diagnostics"] = {"topicPath": DIAGNOSTICS, "expansion": "all"}
    cfg["RawMessages!correction"] = {"topicPath": CORRECTION}
    cfg["3D!robot"] = robot_panel()
    tabs = [
        {"title": "Robot", "layout": {"first": "3D!robot",
                                      "second": _stack(["Plot!tracking", "Plot!reference"]),
                                      "direction": "row", "splitPercentage": 55.0}},
        {"title": "Torque", "layout": _stack(torque_ids)},
        {"title": "Correction alpha", "layout": {"first": "Plot!alpha",
                                                  "second": "RawMessages!correction",
                                                  "direction": "column",
                                                  "splitPercentage": 75.0}},
        {"title": "Diagnostics", "layout": {
            "first": _stack(diag_ids),
            "second": {"first": "DiagnosticSummary!summary",
                       "second": "RawMessages!diagnostics", "direction": "column",
                       "splitPercentage": 40.0},
            "direction": "row", "splitPercentage": 60.0}},
    ]
    cfg["Tab!ilc"] = {"activeTabIdx": 0, "tabs": tabs}
    scripts = user_scripts(tuple(joint_names), limits)
    return {"configById": cfg, "globalVariables": {}, "userNodes": {
        name: {"name": name, "sourceCode": src} for name, src in scripts.items()},
        "linkedGlobalVariables": [], "playbackConfig": {"speed": 1.0}, "layout": "Tab!ilc"}


def write_foxglove_layout(path: Path, joint_names: tuple[str, ...], effort_limits: np.ndarray
                          ) -> Path:
    """Write :func:`foxglove_layout` as JSON (2-space indent, trailing newline)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(foxglove_layout(joint_names, effort_limits), indent=2) + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    """``python -m ilc_experiment.foxglove_layout OUT.json [--robot NAME|MJCF]``."""
    from robot_path.robot_model import load_robot

    p = argparse.ArgumentParser(prog="python -m ilc_experiment.foxglove_layout",
                                description=main.__doc__)
    p.add_argument("out", type=Path, help="layout JSON to write")
    p.add_argument("--robot", default="ur5e", help="shipped robot name or description path")
    a = p.parse_args(argv)
    try:
        robot = load_robot(a.robot)
    except (ValueError, OSError) as e:
        print(f"cannot load robot '{a.robot}': {e}", file=sys.stderr)
        return 2
    print(write_foxglove_layout(a.out, robot.joint_names, robot.limits.effort))
    return 0


if __name__ == "__main__":
    sys.exit(main())
