"""The bringup package's ROS 2 launch files, checked without the launch library.

``launch``/``launch_ros`` are not installable here, so the files are kept to literal
``Node(package=..., executable=...)`` calls and ``PathJoinSubstitution([FindPackageShare(pkg),
...])`` paths, and these tests read them from their AST: each file compiles and defines
``generate_launch_description()``; every package it names is a workspace package, every executable
a console script that package declares, every installed file it points to exists in the source
package, every ``LaunchConfiguration`` is declared; each node gets the scenario's params file and
``use_sim_time``. ``ilc_robot.launch.py`` (against a real arm) starts no simulator and runs on
system time by default.
"""

from __future__ import annotations

import ast
import importlib.metadata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES_DIR = ROOT / "packages"
LAUNCH_DIR = PACKAGES_DIR / "ilc_bringup" / "launch"
DEFAULT_SCENARIO = "ur5e_payload.yaml"
EXPERIMENT_NODES = {("robot_sim", "robot_sim_node"), ("ilc_learner", "ilc_learner_node"),
                    ("topt_planner", "topt_planner_node"), ("ilc_recording", "ilc-record")}
SINGLE_NODE_FILES = {"robot_sim.launch.py": ("robot_sim", "robot_sim_node"),
                     "ilc_learner.launch.py": ("ilc_learner", "ilc_learner_node"),
                     "topt_planner.launch.py": ("topt_planner", "topt_planner_node")}
ROBOT_NODES = EXPERIMENT_NODES - {("robot_sim", "robot_sim_node")}
#: Default params file and use_sim_time of each launch file (others: the default scenario, true).
DEFAULTS = {"ilc_robot.launch.py": ("ur_position_template.yaml", "false")}
#: The files whose planner gates on the nodes they launch.
GATED_FILES = ("ilc_experiment.launch.py", "ilc_robot.launch.py")
LAUNCH_FILES = sorted(LAUNCH_DIR.glob("*.launch.py"))


def _name(func: ast.expr) -> str:
    """Called name of ``f(...)`` or ``mod.f(...)``."""
    return func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")


def calls(tree: ast.AST, name: str) -> list[ast.Call]:
    """Every call of ``name`` in the tree."""
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call) and _name(n.func) == name]


def keyword(call: ast.Call, key: str) -> ast.expr | None:
    """The value of keyword argument ``key`` of a call, if given."""
    return next((k.value for k in call.keywords if k.arg == key), None)


def literal(node: ast.expr | None, what: str) -> str:
    """A string literal, or a failure saying the launch file must keep ``what`` literal."""
    assert isinstance(node, ast.Constant) and isinstance(node.value, str), \
        f"{what} must be a string literal (line {getattr(node, 'lineno', '?')})"
    return node.value


def launch_nodes(tree: ast.AST) -> list[tuple[str, str]]:
    """``(package, executable)`` of every ``Node(...)`` in a launch file."""
    return [(literal(keyword(c, "package"), "Node package"),
             literal(keyword(c, "executable"), "Node executable")) for c in calls(tree, "Node")]


def share_paths(tree: ast.AST) -> list[tuple[str, list[str]]]:
    """``(package, parts)`` of every ``PathJoinSubstitution([FindPackageShare(pkg), *parts])``."""
    out = []
    for call in calls(tree, "PathJoinSubstitution"):
        items = call.args[0].elts
        assert isinstance(items[0], ast.Call) and _name(items[0].func) == "FindPackageShare"
        out.append((literal(items[0].args[0], "FindPackageShare package"),
                    [literal(p, "path part") for p in items[1:]]))
    return out


def declared_arguments(tree: ast.AST) -> dict[str, ast.expr | None]:
    """Launch argument name -> its ``default_value`` expression."""
    return {literal(c.args[0], "argument name"): keyword(c, "default_value")
            for c in calls(tree, "DeclareLaunchArgument")}


def console_scripts(package: str) -> set[str]:
    """Console scripts the installed (``make install``) package declares."""
    dist = importlib.metadata.distribution(package)
    return {ep.name for ep in dist.entry_points.select(group="console_scripts")}


def parse(path: Path) -> ast.Module:
    return ast.parse(path.read_text(), filename=str(path))


def test_the_launch_files_exist():
    names = {p.name for p in LAUNCH_FILES}
    assert {"ilc_experiment.launch.py", "ilc_robot.launch.py", *SINGLE_NODE_FILES} <= names


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_compiles_and_defines_generate_launch_description(path):
    compile(path.read_text(), str(path), "exec")
    funcs = [n for n in parse(path).body if isinstance(n, ast.FunctionDef)
             and n.name == "generate_launch_description"]
    assert len(funcs) == 1, f"{path.name}: no module-level generate_launch_description()"
    args = funcs[0].args
    assert not args.args and not args.posonlyargs and not args.kwonlyargs


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_names_only_declared_executables(path):
    nodes = launch_nodes(parse(path))
    assert nodes, f"{path.name} starts no Node"
    workspace = {p.parent.name for p in PACKAGES_DIR.glob("*/package.xml")}
    for package, exe in nodes:
        assert package in workspace, f"{path.name}: {package} is not a workspace package"
        assert exe in console_scripts(package), \
            f"{path.name}: {package} declares no console script {exe} (packages/{package}/setup.py)"


def test_experiment_starts_sim_learner_planner_and_recorder():
    tree = parse(LAUNCH_DIR / "ilc_experiment.launch.py")
    assert set(launch_nodes(tree)) == EXPERIMENT_NODES
    (recorder,) = [c for c in calls(tree, "Node")
                   if literal(keyword(c, "executable"), "") == "ilc-record"]
    args = keyword(recorder, "arguments")  # ilc-record OUTPUT_DIR
    assert isinstance(args, ast.List) and len(args.elts) == 1
    assert "output_dir" in declared_arguments(tree)


def test_robot_starts_learner_planner_and_recorder_without_a_simulator():
    tree = parse(LAUNCH_DIR / "ilc_robot.launch.py")
    assert set(launch_nodes(tree)) == ROBOT_NODES
    (recorder,) = [c for c in calls(tree, "Node")
                   if literal(keyword(c, "executable"), "") == "ilc-record"]
    args = keyword(recorder, "arguments")  # ilc-record OUTPUT_DIR
    assert isinstance(args, ast.List) and len(args.elts) == 1
    assert "output_dir" in declared_arguments(tree)


def test_robot_planner_waits_for_the_arms_controller():
    """Against a real arm the planner counts the arm's trajectory controller among the
    reference's subscribers (learner, recorder, controller) before its first motion."""
    (planner,) = [c for c in calls(parse(LAUNCH_DIR / "ilc_robot.launch.py"), "Node")
                  if literal(keyword(c, "executable"), "") == "topt_planner_node"]
    count = next(v for d in keyword(planner, "parameters").elts if isinstance(d, ast.Dict)
                 for k, v in zip(d.keys, d.values)
                 if literal(k, "") == "planner.wait_for_subscribers")
    assert isinstance(count, ast.Constant) and count.value == 3


@pytest.mark.parametrize("name", sorted(SINGLE_NODE_FILES))
def test_single_node_file_starts_its_node(name):
    assert launch_nodes(parse(LAUNCH_DIR / name)) == [SINGLE_NODE_FILES[name]]


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_installed_files_it_points_to_exist(path):
    """Each ``share/<pkg>/<parts>`` path is a file of the source package that setup.py installs."""
    paths = share_paths(parse(path))
    assert paths, f"{path.name} names no installed file"
    for package, parts in paths:
        source = PACKAGES_DIR.joinpath(package, *parts)
        assert source.is_file(), f"{path.name}: share/{package}/{'/'.join(parts)}: no {source}"
        setup = (PACKAGES_DIR / package / "setup.py").read_text()
        assert f'glob("{"/".join(parts[:-1])}/*' in setup, f"setup.py does not install {source}"


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_params_file_argument_defaults_to_the_default_scenario(path):
    tree = parse(path)
    args = declared_arguments(tree)
    assert "params_file" in args and "use_sim_time" in args, f"{path.name}: {sorted(args)}"
    default = args["params_file"]
    assert isinstance(default, ast.Call) and _name(default.func) == "PathJoinSubstitution"
    (package, parts), = share_paths(default)
    scenario, sim_time = DEFAULTS.get(path.name, (DEFAULT_SCENARIO, "true"))
    assert (package, parts) == ("ilc_bringup", ["config", scenario])
    assert literal(args["use_sim_time"], "use_sim_time default") == sim_time


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_every_launch_configuration_is_declared(path):
    tree = parse(path)
    used = {literal(c.args[0], "LaunchConfiguration name")
            for c in calls(tree, "LaunchConfiguration")}
    assert used <= set(declared_arguments(tree)), f"{path.name}: undeclared {used}"


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_every_node_gets_params_file_and_use_sim_time(path):
    """``parameters=[params_file, {"use_sim_time": ..., ...}]`` on every node."""
    tree = parse(path)
    params_var = next(t.targets[0].id for t in ast.walk(tree) if isinstance(t, ast.Assign)
                      and isinstance(t.value, ast.Call) and t.value.args
                      and _name(t.value.func) == "LaunchConfiguration"
                      and literal(t.value.args[0], "name") == "params_file")
    for call in calls(tree, "Node"):
        params = keyword(call, "parameters")
        assert isinstance(params, ast.List), f"line {call.lineno}: parameters must be a list"
        first, *rest = params.elts
        assert isinstance(first, ast.Name) and first.id == params_var
        keys = {literal(k, "parameter name") for d in rest if isinstance(d, ast.Dict)
                for k in d.keys}
        assert "use_sim_time" in keys, f"line {call.lineno}: no use_sim_time"


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_every_node_is_respawned(path):
    """A node that dies is started again (issue 12): ``respawn=True`` with a delay."""
    for call in calls(parse(path), "Node"):
        respawn = keyword(call, "respawn")
        assert isinstance(respawn, ast.Constant) and respawn.value is True, \
            f"{path.name} line {call.lineno}: no respawn=True"
        delay = keyword(call, "respawn_delay")
        assert isinstance(delay, ast.Constant) and delay.value > 0, \
            f"{path.name} line {call.lineno}: no respawn_delay"


@pytest.mark.parametrize("name", GATED_FILES)
def test_planner_waits_for_the_recorder_it_launches(name):
    """The planner's start gate names the launched nodes, so no run precedes the recorder."""
    tree = parse(LAUNCH_DIR / name)
    names = {literal(keyword(c, "name"), "Node name") for c in calls(tree, "Node")}
    (planner,) = [c for c in calls(tree, "Node")
                  if literal(keyword(c, "executable"), "") == "topt_planner_node"]
    gate = next(v for d in keyword(planner, "parameters").elts if isinstance(d, ast.Dict)
                for k, v in zip(d.keys, d.values) if literal(k, "") == "planner.wait_for_nodes")
    assert set(literal(gate, "wait_for_nodes").split(",")) == names - {"topt_planner"}


@pytest.mark.parametrize("name", ["robot_sim.launch.py", "ilc_experiment.launch.py"])
def test_simulator_loads_no_gl(name):
    # as ilc-experiment starts it (ilc_experiment/ros_experiment.py): MuJoCo picks its GL
    # backend at import, and the simulator node renders nothing
    sims = [c for c in calls(parse(LAUNCH_DIR / name), "Node")
            if literal(keyword(c, "executable"), "") == "robot_sim_node"]
    assert len(sims) == 1, f"{name} starts {len(sims)} simulators"
    env = keyword(sims[0], "additional_env")
    assert isinstance(env, ast.Dict), f"{name}: robot_sim has no additional_env"
    pairs = {literal(k, "env name"): literal(v, "env value")
             for k, v in zip(env.keys, env.values, strict=True)}
    assert pairs.get("MUJOCO_GL") == "disable", pairs
