"""The colcon workspace as a ROS user builds and runs it.

``ros2_ws/src`` holds relative links to ``packages/<pkg>``. Each build mode (plain and
``--symlink-install``) is built once into a temporary directory; then, in the environment that
``install/setup.bash`` gives (on top of the venv, as README says), every console script declared
in a package's ``setup.py`` must resolve through ament_index_python exactly as ``ros2 run`` does
(package prefix + ``lib/<pkg>/<exe>``, executable, venv interpreter). Node executables (``*_node``,
and the recorder ``ilc-record OUTPUT_DIR``) must start with ``--ros-args``, appear in the ROS graph
under the remapped name and exit 0 on SIGINT; the other executables are command-line tools and
must answer ``--help``.

An executable whose module file is not written yet is skipped with that reason; everything else
fails. DDS discovery stays on this machine (LOCALHOST) on a private domain.
"""

from __future__ import annotations

import ast
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

ROOT = Path(__file__).resolve().parents[1]
PACKAGES_DIR = ROOT / "packages"
WS_SRC = ROOT / "ros2_ws" / "src"
VENV_PREFIX = Path(sys.prefix)
COLCON = VENV_PREFIX / "bin" / "colcon"
PROBE_DOMAIN_ID = 87  # private to this file; other tests use their own ids
TEST_SCENARIO = "planar2_payload.yaml"  # ilc_bringup/config: the fast scenario for tests
STARTUP_TIMEOUT_S = 60.0  # imports of pinocchio, casadi and MuJoCo on a busy 2-core machine
ALIVE_S = 2.0  # a started node must stay up this long after it joined the graph
SHUTDOWN_TIMEOUT_S = 15.0
# Nodes whose executable does not end in ``_node``: name -> positional arguments before --ros-args
# (``{tmp}`` is the test's temporary directory).
NODE_POSITIONALS = {"ilc-record": ["{tmp}/mcap"],  # ilc-record OUTPUT_DIR
                    "ilc-foxglove": []}
#: Parameters a node needs in the test beyond the scenario: the Foxglove server on any free port.
NODE_PARAMETERS = {"ilc-foxglove": ["-p", "foxglove.port:=0"]}
INTERFACE_PACKAGE = "ilc_interfaces"  # rosidl messages, ament_cmake


@dataclass(frozen=True)
class EntryPoint:
    """One ``console_scripts`` entry of a package's setup.py: ``exe = module:func``."""

    package: str
    exe: str
    module: str

    @property
    def is_node(self) -> bool:
        """``*_node`` executables and ``NODE_POSITIONALS`` are ROS nodes; the rest are tools."""
        return self.exe.endswith("_node") or self.exe in NODE_POSITIONALS

    @property
    def module_file(self) -> Path | None:
        """Source file of the entry point's module, or None while it is not written."""
        base = PACKAGES_DIR / self.package / Path(*self.module.split("."))
        for candidate in (base.with_suffix(".py"), base / "__init__.py"):
            if candidate.is_file():
                return candidate
        return None


def workspace_packages() -> list[str]:
    """Names of the ament packages under packages/ (folders with a package.xml)."""
    return sorted(p.parent.name for p in PACKAGES_DIR.glob("*/package.xml"))


def console_scripts(package: str) -> list[EntryPoint]:
    """The ``console_scripts`` entries of ``packages/<package>/setup.py``, read from its AST
    (none for an ament_cmake package such as the interface package)."""
    setup_py = PACKAGES_DIR / package / "setup.py"
    if not setup_py.is_file():
        return []
    tree = ast.parse(setup_py.read_text())
    out = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Dict):
            continue
        for key, value in zip(node.keys, node.values):
            if isinstance(key, ast.Constant) and key.value == "console_scripts":
                for spec in ast.literal_eval(value):
                    exe, target = (part.strip() for part in spec.split("="))
                    out.append(EntryPoint(package, exe, target.split(":")[0].strip()))
    return out


ENTRY_POINTS = [ep for pkg in workspace_packages() for ep in console_scripts(pkg)]
NODES = [ep for ep in ENTRY_POINTS if ep.is_node]
TOOLS = [ep for ep in ENTRY_POINTS if not ep.is_node]


def ros2run_executable_path(package: str, executable: str) -> str | None:
    """Resolve ``ros2 run <package> <executable>`` as ros2run (Jazzy) does.

    ros2pkg.api.get_executable_paths walks ``<prefix>/lib/<package>`` (skipping dot folders) for
    files with the executable bit; ros2run.api.get_executable_path picks the exact basename match.
    """
    base_path = os.path.join(get_package_prefix(package), "lib", package)
    matches = []
    for dirpath, dirnames, filenames in os.walk(base_path):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for filename in sorted(filenames):
            path = os.path.join(dirpath, filename)
            if os.access(path, os.X_OK) and filename == executable:
                matches.append(path)
    assert len(matches) <= 1, f"ros2 run would refuse: several executables {matches}"
    return matches[0] if matches else None


@dataclass
class BuiltWorkspace:
    """A colcon build of ros2_ws/src in a temporary directory, and its sourced environment."""

    mode: str
    build_base: Path
    install_base: Path
    env: dict[str, str]
    log_dir: Path


def sourced_environment(install_base: Path) -> dict[str, str]:
    """Environment after ``AMENT_PREFIX_PATH=<venv>; source install/setup.bash`` (README steps)."""
    base = {k: v for k, v in os.environ.items()
            if k not in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH")}
    base["AMENT_PREFIX_PATH"] = str(VENV_PREFIX)
    out = subprocess.run(
        ["bash", "-c", 'source "$1/setup.bash" && env -0', "bash", str(install_base)],
        env=base, capture_output=True, check=True, timeout=60,
    ).stdout.decode()
    return dict(item.split("=", 1) for item in out.split("\0") if "=" in item)


@pytest.fixture(scope="module", params=["install", "symlink-install"])
def workspace(request, tmp_path_factory) -> BuiltWorkspace:
    """Build the workspace once per mode with the venv's colcon, the way README says."""
    assert COLCON.is_file(), f"colcon missing from the venv at {COLCON} (colcon-common-extensions)"
    root = tmp_path_factory.mktemp(f"colcon-{request.param}")
    cmd = [str(COLCON), "--log-base", str(root / "log"), "build",
           "--base-paths", str(WS_SRC),
           "--build-base", str(root / "build"), "--install-base", str(root / "install"),
           "--executor", "sequential",
           "--event-handlers", "desktop_notification-", "terminal_title-"]
    if request.param == "symlink-install":
        cmd.append("--symlink-install")
    # ROS 2 from the venv: the interface package's cmake finds it through AMENT_PREFIX_PATH.
    env = {**os.environ, "COLCON_HOME": str(root / "colcon_home"),
           "AMENT_PREFIX_PATH": str(VENV_PREFIX)}
    done = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"colcon build: {done.stdout[-4000:]}\n{done.stderr[-4000:]}"
    n = len(workspace_packages())
    assert f"Summary: {n} packages finished" in done.stdout, done.stdout[-2000:]
    log_dir = root / "roslog"
    log_dir.mkdir()
    return BuiltWorkspace(request.param, root / "build", root / "install",
                          sourced_environment(root / "install"), log_dir)


@pytest.fixture(scope="module")
def graph_probe():
    """An rclpy node in its own context on the probe domain, to watch the ROS graph."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        mp.setenv("ROS_DOMAIN_ID", str(PROBE_DOMAIN_ID))
        mp.delenv("ROS_STATIC_PEERS", raising=False)
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=PROBE_DOMAIN_ID,
                   signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("colcon_workspace_probe", context=context)
        try:
            yield node
        finally:
            node.destroy_node()
            context.try_shutdown()


def node_env(ws: BuiltWorkspace) -> dict[str, str]:
    """The sourced environment with discovery on this machine and the probe domain."""
    env = dict(ws.env)
    env.pop("ROS_STATIC_PEERS", None)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(PROBE_DOMAIN_ID),
               ROS_LOG_DIR=str(ws.log_dir), PYTHONUNBUFFERED="1", MPLBACKEND="Agg")
    return env


def resolve_in(ws: BuiltWorkspace, package: str, exe: str, monkeypatch) -> str | None:
    """ros2run resolution with the workspace's sourced AMENT_PREFIX_PATH."""
    monkeypatch.setenv("AMENT_PREFIX_PATH", ws.env["AMENT_PREFIX_PATH"])
    return ros2run_executable_path(package, exe)


def require_module(ep: EntryPoint) -> None:
    """Every declared entry point must have its module (a missing one is a failure, not a skip)."""
    assert ep.module_file is not None, (
        f"{ep.package}/{ep.exe}: module {ep.module} does not exist "
        f"(no packages/{ep.package}/{ep.module.replace('.', '/')}.py)")


def test_src_links_every_package_relatively():
    """ros2_ws/src/<pkg> -> ../../packages/<pkg> for every package, and nothing else."""
    entries = sorted(p.name for p in WS_SRC.iterdir())
    assert entries == workspace_packages()
    for name in entries:
        link = WS_SRC / name
        assert link.is_symlink(), f"{link} is not a symlink"
        assert os.readlink(link) == f"../../packages/{name}"
        assert (link / "package.xml").is_file()


def test_colcon_finds_the_packages_with_their_build_types():
    """``colcon list`` over ros2_ws/src sees each package once: the interface package as
    ament_cmake (rosidl), all others as ament_python."""
    done = subprocess.run([str(COLCON), "--log-base", os.devnull, "list", "--base-paths",
                           str(WS_SRC)], capture_output=True, text=True, timeout=60, check=True)
    rows = [line.split("\t") for line in done.stdout.splitlines() if line.strip()]
    assert sorted(r[0] for r in rows) == workspace_packages()
    types = {r[0]: r[2] for r in rows}
    assert types.pop(INTERFACE_PACKAGE) == "(ros.ament_cmake)"
    assert set(types.values()) == {"(ros.ament_python)"}


def test_expected_executables_are_declared():
    """The node executables README names are console scripts of their packages."""
    declared = {(ep.package, ep.exe) for ep in ENTRY_POINTS}
    for pair in [("robot_sim", "robot_sim_node"), ("ilc_learner", "ilc_learner_node"),
                 ("topt_planner", "topt_planner_node"), ("ilc_experiment", "ilc-experiment")]:
        assert pair in declared, f"{pair} not declared in packages/{pair[0]}/setup.py"


def test_ament_index_lists_every_package(workspace, monkeypatch):
    """setup.bash puts each install/<pkg> on AMENT_PREFIX_PATH, ahead of the venv."""
    prefixes = workspace.env["AMENT_PREFIX_PATH"].split(os.pathsep)
    assert prefixes[-1] == str(VENV_PREFIX)
    monkeypatch.setenv("AMENT_PREFIX_PATH", workspace.env["AMENT_PREFIX_PATH"])
    for pkg in workspace_packages():
        assert get_package_prefix(pkg) == str(workspace.install_base / pkg)
        manifest = Path(get_package_share_directory(pkg)) / "package.xml"
        assert f"<name>{pkg}</name>" in manifest.read_text()
    assert get_package_prefix("rclpy") == str(VENV_PREFIX)  # ROS itself from the venv


def test_python_packages_import_from_the_workspace(workspace):
    """In the sourced environment each package is imported from the colcon build, not the venv."""
    pkgs = [p for p in workspace_packages() if (PACKAGES_DIR / p / p).is_dir()]
    code = ("import importlib.util, sys\n"
            "for p in sys.argv[1:]: print(importlib.util.find_spec(p).origin)")
    done = subprocess.run([sys.executable, "-c", code, *pkgs], env=node_env(workspace),
                          capture_output=True, text=True, timeout=60, check=True)
    where = workspace.build_base if workspace.mode == "symlink-install" else workspace.install_base
    for pkg, origin in zip(pkgs, done.stdout.split()):
        assert Path(origin).is_relative_to(where / pkg), f"{pkg} imported from {origin}"


def test_interface_package_loads_from_the_workspace(workspace):
    """The sourced environment imports the workspace's generated ModelCorrection, its type
    support loads (a message serializes) and ament_index finds the .msg definition there."""
    code = ("import sys\n"
            "from ilc_interfaces.msg import ModelCorrection\n"
            "from rclpy.serialization import serialize_message\n"
            "from ament_index_python.packages import get_package_share_directory\n"
            "m = ModelCorrection(iteration=3, joint_names=['j'], s=[0.0, 1.0], alpha=[1.0, 2.0])\n"
            "print(sys.modules['ilc_interfaces'].__file__)\n"
            "print(len(serialize_message(m)))\n"
            "print(get_package_share_directory('ilc_interfaces'))\n")
    done = subprocess.run([sys.executable, "-c", code], env=node_env(workspace),
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    origin, size, share = done.stdout.split()
    pkg_dir = workspace.install_base / INTERFACE_PACKAGE
    assert Path(origin).is_relative_to(pkg_dir), f"ilc_interfaces imported from {origin}"
    assert int(size) > 4
    assert Path(share) == pkg_dir / "share" / INTERFACE_PACKAGE
    assert (Path(share) / "msg" / "ModelCorrection.msg").is_file()


def test_bringup_holds_no_python_module():
    """ilc_bringup is a bringup package: launch and config files only, no Python outside launch/."""
    src = PACKAGES_DIR / "ilc_bringup"
    code = sorted(str(p.relative_to(src)) for p in src.rglob("*.py")
                  if p.parts[len(src.parts)] != "launch" and p.name != "setup.py")
    assert code == []
    assert not (src / "ilc_bringup").exists()


def test_bringup_share_holds_launch_and_config(workspace, monkeypatch):
    """share/ilc_bringup/{launch,config} hold the package's launch files and scenario files."""
    monkeypatch.setenv("AMENT_PREFIX_PATH", workspace.env["AMENT_PREFIX_PATH"])
    share = Path(get_package_share_directory("ilc_bringup"))
    src = PACKAGES_DIR / "ilc_bringup"
    launch = sorted(p.name for p in (src / "launch").glob("*.py"))
    assert "ilc_experiment.launch.py" in launch
    for sub, names in (("launch", launch),
                       ("config", sorted(p.name for p in (src / "config").glob("*.yaml")))):
        assert sorted(p.name for p in (share / sub).iterdir()) == names
        for name in names:
            assert (share / sub / name).read_bytes() == (src / sub / name).read_bytes()


@pytest.mark.parametrize("ep", ENTRY_POINTS, ids=lambda ep: f"{ep.package}-{ep.exe}")
def test_executable_resolves_like_ros2_run(workspace, ep, monkeypatch):
    """``ros2 run <pkg> <exe>`` finds install/<pkg>/lib/<pkg>/<exe>, run by the venv's Python."""
    path = resolve_in(workspace, ep.package, ep.exe, monkeypatch)
    expected = workspace.install_base / ep.package / "lib" / ep.package / ep.exe
    assert path == str(expected), f"ros2 run {ep.package} {ep.exe} resolves to {path}"
    shebang = Path(path).read_text().splitlines()[0]
    interpreter = Path(shebang.removeprefix("#!").split()[0])
    assert interpreter.parent == VENV_PREFIX / "bin", f"{path}: shebang {shebang!r}"
    assert os.access(interpreter, os.X_OK)


def _wait_for_node(probe, name: str, proc: subprocess.Popen, timeout: float) -> float:
    """Seconds until ``/name`` is in the ROS graph; fails if the process exits first."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if ("/" + name) in {ns.rstrip("/") + "/" + n
                            for n, ns in probe.get_node_names_and_namespaces()}:
            return time.monotonic() - start
        if proc.poll() is not None:
            return -1.0
        time.sleep(0.1)
    return float("inf")


def _tail(out: Path, err: Path) -> str:
    """The end of a process's captured stdout and stderr, for failure messages."""
    return f"\n--- stdout\n{out.read_text()[-3000:]}\n--- stderr\n{err.read_text()[-3000:]}"


@pytest.mark.parametrize("ep", NODES, ids=lambda ep: f"{ep.package}-{ep.exe}")
def test_node_starts_with_ros_args_and_stops_on_sigint(workspace, ep, graph_probe, monkeypatch,
                                                        tmp_path):
    """The built node runs with ``--ros-args``, joins the graph renamed, exits 0 on SIGINT."""
    require_module(ep)
    path = resolve_in(workspace, ep.package, ep.exe, monkeypatch)
    assert path is not None
    name = f"colcon_probe_{ep.exe.replace('-', '_')}_{os.getpid()}"
    positionals = [a.format(tmp=tmp_path) for a in NODE_POSITIONALS.get(ep.exe, [])]
    cmd = [path, *positionals, "--ros-args", "-r", f"__node:={name}", "-p", "use_sim_time:=true",
           *NODE_PARAMETERS.get(ep.exe, [])]
    scenario = Path(get_package_share_directory("ilc_bringup")) / "config" / TEST_SCENARIO
    if scenario.is_file():
        cmd += ["--params-file", str(scenario)]
    out, err = tmp_path / "stdout.txt", tmp_path / "stderr.txt"
    with out.open("wb") as fo, err.open("wb") as fe:
        proc = subprocess.Popen(cmd, env=node_env(workspace), stdout=fo, stderr=fe,
                                stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        joined = _wait_for_node(graph_probe, name, proc, STARTUP_TIMEOUT_S)
        assert joined >= 0, f"{ep.exe} exited with {proc.returncode} early{_tail(out, err)}"
        assert joined < STARTUP_TIMEOUT_S, f"{ep.exe} never joined the graph{_tail(out, err)}"
        time.sleep(ALIVE_S)
        assert proc.poll() is None, f"{ep.exe} died after joining{_tail(out, err)}"
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        rc = proc.wait(timeout=SHUTDOWN_TIMEOUT_S)
        assert rc == 0, f"{ep.exe} exited with {rc} on SIGINT{_tail(out, err)}"
        assert "Traceback" not in err.read_text(), f"{ep.exe} printed a traceback{_tail(out, err)}"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


@pytest.mark.parametrize("ep", TOOLS, ids=lambda ep: f"{ep.package}-{ep.exe}")
def test_tool_answers_help(workspace, ep, monkeypatch):
    """A command-line tool of the workspace runs from its installed path and prints its usage."""
    require_module(ep)
    path = resolve_in(workspace, ep.package, ep.exe, monkeypatch)
    assert path is not None
    done = subprocess.run([path, "--help"], env=node_env(workspace), capture_output=True,
                          text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, f"{ep.exe} --help: {done.returncode}\n{done.stderr[-3000:]}"
    assert "usage" in done.stdout.lower(), done.stdout[-2000:]
