"""The package layering of docs/architecture.md, checked on the source: who may import whom.

Each rule reads the ``import`` statements of every module of a package (its tests excluded) with
``ast`` and fails naming the module and the import that breaks the rule.
"""

from __future__ import annotations

import ast
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ROOT / "packages"
PROJECT = ("robot_path", "ilc_ros_common", "topt_planner", "ilc_learner", "robot_sim",
           "ilc_recording", "ilc_experiment", "ilc_foxglove", "ilc_sweep")
#: Project packages each package may import (besides itself).
ALLOWED = {
    "robot_path": set(),
    "ilc_ros_common": {"robot_path"},
    "topt_planner": {"robot_path", "ilc_ros_common"},
    "ilc_learner": {"robot_path", "ilc_ros_common"},
    "robot_sim": {"robot_path", "ilc_ros_common"},
    "ilc_recording": {"ilc_ros_common", "robot_path"},  # robot_path.stamps only (test_run_router)
    "ilc_experiment": set(PROJECT) - {"ilc_experiment", "ilc_foxglove", "ilc_sweep"},
    "ilc_sweep": {"ilc_experiment", "robot_path", "ilc_learner", "topt_planner"},
    "ilc_foxglove": {"robot_path", "ilc_ros_common", "ilc_recording"},
}
#: Modules that are ROS adapters (nodes, their publishers, ROS commands and plumbing); all others
#: are pure.
#: (ilc_ros_common is the ROS plumbing package as a whole and is not checked here.)
ROS_MODULE = re.compile(r"(_node|_output|recorder|replay|ros_experiment|bag_report"
                        r"|diagnostics_collector|bag_io|bag_qos|msg_definitions|foxglove_layout"
                        r"|resume|correction_transport)\.py$")
ROS_ROOTS = {"rclpy", "rcl_interfaces", "builtin_interfaces"}  # ament_index: file lookup only


#: Modules of ilc_ros_common that import no ROS package (contracts a pure module may use).
PURE_COMMON = {"ilc_ros_common.diagnostics_contract", "ilc_ros_common.run_identity",
               "ilc_ros_common.speedups.profile", "ilc_ros_common.protocol_actions"}


def imported_modules(path: Path, root: str) -> set[str]:
    """Full names of the modules under ``root`` that ``path`` imports."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] == root)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                and node.module.split(".")[0] == root:
            out.add(node.module)
    return out


def imported_roots(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports (absolute imports only)."""
    roots = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            roots.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module.split(".")[0])
    return roots


def modules(package: str) -> list[Path]:
    return sorted((PACKAGES / package / package).rglob("*.py"))


@pytest.mark.parametrize("package", PROJECT)
def test_package_imports_only_what_it_may(package):
    """A package imports only the project packages below it in docs/architecture.md."""
    bad = [f"{m.relative_to(ROOT)} imports {r}" for m in modules(package)
           for r in imported_roots(m) & set(PROJECT) - ALLOWED[package] - {package}]
    assert bad == []


@pytest.mark.parametrize("package", [p for p in PROJECT if p != "ilc_ros_common"])
def test_algorithms_import_no_ros(package):
    """Pure modules (everything but nodes and ROS plumbing) import no ROS package."""
    bad = []
    for m in modules(package):
        if ROS_MODULE.search(m.name):
            continue
        ros = {r for r in imported_roots(m)
               if r in ROS_ROOTS or r.endswith("_msgs") or r == "ilc_ros_common"}
        if "ilc_ros_common" in ros and imported_modules(m, "ilc_ros_common") <= PURE_COMMON:
            ros.discard("ilc_ros_common")
        bad += [f"{m.relative_to(ROOT)} imports {r}" for r in sorted(ros)]
    assert bad == []


def test_shared_core_imports_no_ros_at_all():
    """robot_path is usable without ROS: none of its modules imports a ROS package."""
    bad = [f"{m.name}: {r}" for m in modules("robot_path") for r in imported_roots(m)
           if r in ROS_ROOTS or r.endswith("_msgs")]
    assert bad == []


#: Packages that must work without the simulator's engine: the core and the two algorithms.
WITHOUT_MUJOCO = ("robot_path", "topt_planner", "ilc_learner")


def package_files(package: str) -> list[Path]:
    """Every Python file of a package, its tests included."""
    return sorted(p for p in (PACKAGES / package).rglob("*.py") if ".egg-info" not in str(p))


def declared_dependencies(package: str) -> set[str]:
    """The package.xml dependencies of ``package``, followed through the project's packages."""
    seen: set[str] = set()
    todo = [package]
    while todo:
        name = todo.pop()
        xml = ET.parse(PACKAGES / name / "package.xml").getroot()
        for dep in xml:
            if dep.tag.endswith("depend") and dep.text and dep.text.strip() not in seen:
                seen.add(dep.text.strip())
                if (PACKAGES / dep.text.strip() / "package.xml").is_file():
                    todo.append(dep.text.strip())
    return seen


def install_requires(package: str) -> list[str]:
    """The ``install_requires`` strings of a package's setup.py."""
    tree = ast.parse((PACKAGES / package / "setup.py").read_text())
    return [elt.value for node in ast.walk(tree) if isinstance(node, ast.keyword)
            and node.arg == "install_requires" for elt in ast.walk(node.value)
            if isinstance(elt, ast.Constant) and isinstance(elt.value, str)]


@pytest.mark.parametrize("package", WITHOUT_MUJOCO)
def test_core_and_algorithms_need_no_mujoco(package):
    """robot_path, topt_planner and ilc_learner (their tests included) import neither MuJoCo nor
    the simulator, and declare no MuJoCo dependency, not even through another package."""
    bad = [f"{m.relative_to(ROOT)} imports {r}" for m in package_files(package)
           for r in imported_roots(m) if r in {"mujoco", "robot_sim"}]
    bad += [f"{package} depends on {d}" for d in sorted(declared_dependencies(package))
            if "mujoco" in d.lower() or d == "robot_sim"]
    bad += [f"{package}/setup.py requires {r}" for r in install_requires(package)
            if "mujoco" in r.lower()]
    assert bad == []


def test_the_mujoco_rule_is_not_vacuous():
    """The check above sees what it looks for: the simulator imports and declares MuJoCo."""
    assert any("mujoco" in imported_roots(m) for m in package_files("robot_sim"))
    assert "mujoco-pip" in declared_dependencies("robot_sim")
    assert "mujoco-pip" in declared_dependencies("ilc_experiment")  # through robot_sim
    assert install_requires("robot_path") == ["setuptools"]


def test_nothing_cites_files_outside_the_repository():
    """Code, tests and docs cite only files inside the repository."""
    pattern = re.compile(r"\.\./shared|DESIGN\.md")
    files = [p for base in ("packages", "tests", "docs", "benchmarks") for p in
             (ROOT / base).rglob("*") if p.suffix in {".py", ".md", ".yaml", ".xml", ".json"}
             and ".egg-info" not in str(p)] + [ROOT / "README.md"]
    bad = [str(p.relative_to(ROOT)) for p in files if p.is_file() and p != Path(__file__)
           and pattern.search(p.read_text(errors="replace"))]
    assert bad == []
