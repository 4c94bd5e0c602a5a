"""The Foxglove layout (issue 15 item 3): the shipped ``docs/foxglove/ilc_layout.json`` is the
generated one for the default robot, it reads only topics a real recording holds (fixture
``recorded_experiment``: a ROS experiment recorded by the runner), every plotted path names a
field its user script declares, the 3D panel draws the recorded robot (its URDF topic, the
measured and the ghost's frames, the tool path) and the runner writes the layout of its own
robot."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from ilc_experiment.foxglove_layout import foxglove_layout
from ilc_recording.bag_io import BagReader
from ilc_recording.robot_view import REFERENCE_PREFIX
from robot_path.robot_model import load_robot
from rosbags.typesys import Stores, get_typestore

ROOT = Path(__file__).resolve().parents[3]
SHIPPED = ROOT / "docs" / "foxglove" / "ilc_layout.json"


def _scripts(layout: dict) -> dict[str, dict]:
    """Per user script: its inputs, output topic and the fields of its Output type."""
    out = {}
    for node in layout["userNodes"].values():
        src = node["sourceCode"]
        inputs = json.loads(re.search(r"export const inputs = (\[.*?\]);", src).group(1))
        output = re.search(r'export const output = "(.*?)";', src).group(1)
        body = re.search(r"type Output = \{(.*?)\n\};", src, re.S).group(1)
        fields = dict(re.findall(r"^\s*(\w+): (number\[\]|number);", body, re.M))
        out[output] = {"inputs": inputs, "fields": fields}
    return out


def _panel_ids(tree) -> list[str]:
    if isinstance(tree, str):
        return [tree]
    return _panel_ids(tree["first"]) + _panel_ids(tree["second"])


def test_shipped_layout_is_the_generated_one_for_the_default_robot():
    robot = load_robot("ur5e")
    assert json.loads(SHIPPED.read_text()) == foxglove_layout(robot.joint_names,
                                                              robot.limits.effort), (
        "regenerate: python -m ilc_experiment.foxglove_layout docs/foxglove/ilc_layout.json")


def test_layout_reads_recorded_topics_and_plots_declared_fields(recorded_experiment):
    exp = recorded_experiment
    robot = load_robot("planar2")
    written = json.loads((exp.out_dir / "foxglove_layout.json").read_text())
    layout = foxglove_layout(robot.joint_names, robot.limits.effort)
    assert written == layout  # the runner wrote its robot's layout
    with BagReader(sorted(exp.bag_dir.glob("run_*.mcap"))[0]) as bag:
        recorded = {m.topic for m in bag.raw_messages()}  # topics with messages
    scripts = _scripts(layout)
    assert set(scripts) == {"/studio_script/ilc_torque", "/studio_script/ilc_alpha",
                            "/studio_script/ilc_metrics"}
    for out, s in scripts.items():
        assert s["inputs"] and set(s["inputs"]) <= recorded, (out, s["inputs"], recorded)
    n = len(robot.joint_names)
    assert scripts["/studio_script/ilc_alpha"]["fields"] == {
        "iteration": "number", "s": "number[]", **{f"j{j}": "number[]" for j in range(n)}}
    src = layout["userNodes"]["ilc_torque"]["sourceCode"]
    assert json.dumps([float(v) for v in robot.limits.effort]) in src

    cfg = layout["configById"]
    tabs = cfg["Tab!ilc"]["tabs"]
    assert [t["title"] for t in tabs] == ["Robot", "Torque", "Correction alpha",
                                          "Diagnostics"]
    used = [p for t in tabs for p in _panel_ids(t["layout"])]
    assert layout["layout"] == "Tab!ilc" and sorted([*used, "Tab!ilc"]) == sorted(cfg)
    assert len([p for p in used if p.startswith("Plot!torque")]) == n
    plotted = 0
    for pid in used:
        panel = cfg[pid]
        paths = [p["value"] for p in panel.get("paths", [])]
        if "xAxisPath" in panel:
            paths.append(panel["xAxisPath"]["value"])
        for path in paths:
            m = re.fullmatch(r"(/studio_script/\w+)\.(\w+)(\[(\d+|:)\])?", path)
            assert m, path
            fields = scripts[m.group(1)]["fields"]
            assert m.group(2) in fields, path
            if m.group(4) is not None:  # an array field, indexed by a joint
                assert fields[m.group(2)] == "number[]", path
                assert m.group(4) == ":" or int(m.group(4)) < n, path
            plotted += 1
        if "topicPath" in panel or "topicToRender" in panel:
            assert panel.get("topicPath", panel.get("topicToRender")) in recorded, pid
    assert plotted > 4 * n


def test_layout_needs_one_positive_limit_per_joint():
    with pytest.raises(ValueError, match="2 positive effort limits"):
        foxglove_layout(("a", "b"), [1.0])
    with pytest.raises(ValueError, match="positive"):
        foxglove_layout(("a", "b"), [1.0, 0.0])


def _as_javascript(ts: str) -> str:
    """The alpha script as plain JavaScript: its type annotations and exports removed."""
    js = ts.replace('import { Input } from "./types";', "")
    js = re.sub(r"type Output = \{.*?\n\};", "", js, flags=re.S)
    js = js.replace("export const ", "const ").replace("export default function", "function")
    js = re.sub(r"\(event: Input<[^>]*>\): Output \| undefined", "(event)", js)
    return re.sub(r": (any\[\]|any|number\[\]\[\]|number\[\]|number|string\[\])(?=[ ,;=)])",
                  "", js)


@pytest.mark.skipif(shutil.which("node") is None, reason="no node to run the user script")
def test_alpha_script_splits_both_correction_forms(tmp_path):
    """The ilc_alpha user script run on a ModelCorrection (joint order of its own) and on an
    older recording's Float64MultiArray table gives each joint's alpha along s."""
    from ilc_experiment.foxglove_layout import user_scripts

    js = _as_javascript(user_scripts(("a", "b"), np.array([1.0, 2.0]))["ilc_alpha"])
    js += """
const current = {joint_names: ["b", "a"], s: [0, 0.5, 1], alpha: [1, 2, 3, 4, 5, 6],
                 iteration: 4};
const older = {layout: {dim: [{label: "s", size: 2}, {label: "s,a,b", size: 3}],
                        data_offset: 2}, data: [0, 7, 8, 1, 9, 10]};
console.log(JSON.stringify([script({message: current}), script({message: older})]));
"""
    (tmp_path / "alpha.js").write_text(js)
    done = subprocess.run(["node", str(tmp_path / "alpha.js")], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == [
        {"iteration": 4, "s": [0, 0.5, 1], "j0": [2, 4, 6], "j1": [1, 3, 5]},
        {"iteration": 2, "s": [0, 1], "j0": [7, 9], "j1": [8, 10]}]


def test_the_3d_panel_draws_the_recorded_arm_its_ghost_and_the_tool_path(recorded_experiment):
    """The Robot tab's 3D panel: two URDF layers on the recorded /robot_description, one on the
    measured frames and one on the ghost's (``reference/``), both frame sets on the recorded
    /tf; the tool path topic is recorded; transforms are not preloaded."""
    layout = json.loads((recorded_experiment.out_dir / "foxglove_layout.json").read_text())
    cfg = layout["configById"]
    robot_tab = cfg["Tab!ilc"]["tabs"][0]
    assert robot_tab["title"] == "Robot" and "3D!robot" in _panel_ids(robot_tab["layout"])
    assert {"Plot!tracking", "Plot!reference"} <= set(_panel_ids(robot_tab["layout"]))
    panel = cfg["3D!robot"]
    urdfs = [la for la in panel["layers"].values() if la["layerId"] == "foxglove.Urdf"]
    assert sorted(la["framePrefix"] for la in urdfs) == ["", REFERENCE_PREFIX]
    assert {(la["sourceType"], la["topic"], la["visible"]) for la in urdfs} == {
        ("topic", "/robot_description", True)}
    ghost = next(la for la in urdfs if la["framePrefix"])
    assert int(ghost["fallbackColor"][7:9], 16) < 255  # translucent
    assert panel["scene"]["transforms"]["enablePreloading"] is False
    assert [t for t, v in panel["topics"].items() if v["visible"]] == ["/ilc/tool_path"]

    store = get_typestore(Stores.ROS2_JAZZY)
    with BagReader(sorted(recorded_experiment.bag_dir.glob("run_*.mcap"))[0]) as bag:
        recorded = {m.topic for m in bag.raw_messages()}
        assert {"/robot_description", "/tf", "/tf_static", "/ilc/tool_path"} <= recorded
        urdf = next(bag.messages(["/robot_description"])).message.data
        frames = {t.child_frame_id for m in bag.raw_messages(["/tf", "/tf_static"])
                  for t in store.deserialize_cdr(m.data, m.type_name).transforms}
    links = re.findall(r'<link name="([^"]+)"', urdf)
    root = {t for t in links if f'<child link="{t}"/>' not in urdf}
    for la in urdfs:  # every link the layer draws has a recorded pose (the root: the origin)
        drawn = {la["framePrefix"] + link for link in links} - set(root)
        assert drawn <= frames, (la["label"], drawn - frames)
