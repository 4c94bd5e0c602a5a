"""docker/: the image installs the project with CI's own step, compose wires the nodes together.

Docker does not run on this machine, so these tests read the files: every path the Dockerfile
copies exists in the build context, the only project install step is ``make install`` (what
``.ci/run`` runs through ``make test``), the entrypoint is valid bash, and compose.yaml parses,
puts simulator, learner, planner and recorder on one bridge network with SUBNET discovery on one
domain, runs each as the executable ``ros2 run`` resolves to, with an existing scenario params
file, and gives the recorder a named volume for its MCAP files.
"""

from __future__ import annotations

import fnmatch
import importlib.metadata
import os
import re
import shlex
import subprocess
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
DOCKER = ROOT / "docker"
IMAGE_HOME = "/opt/ilc"  # WORKDIR of the image, where the repository is copied
NODE_SERVICES = {"robot_sim": ("robot_sim", "robot_sim_node"),
                 "ilc_learner": ("ilc_learner", "ilc_learner_node"),
                 "topt_planner": ("topt_planner", "topt_planner_node"),
                 "recorder": ("ilc_recording", "ilc-record")}
POSITIONALS = {"ilc-record": 1}  # ilc-record OUTPUT_DIR --ros-args ...
INTERPOLATION = re.compile(r"\$\{(\w+):-([^}]*)\}")


def instructions() -> list[tuple[str, str]]:
    """``(INSTRUCTION, arguments)`` of docker/Dockerfile, continuation lines joined."""
    text = re.sub(r"\\\n", " ", (DOCKER / "Dockerfile").read_text())
    out = []
    for line in text.splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            word, _, rest = line.partition(" ")
            out.append((word.upper(), rest.strip()))
    return out


def dockerignore() -> list[str]:
    lines = (ROOT / ".dockerignore").read_text().splitlines()
    return [ln.strip() for ln in lines if ln.strip() and not ln.startswith("#")]


def compose() -> dict:
    return yaml.safe_load((DOCKER / "compose.yaml").read_text())


def with_defaults(value: str) -> str:
    """A compose string with each ``${VAR:-default}`` replaced by its default."""
    return INTERPOLATION.sub(lambda m: m.group(2), value)


def in_repo(image_path: str) -> Path:
    """The source of an image path under the install tree, e.g. share/ilc_bringup/config/x."""
    rel = Path(image_path).relative_to(IMAGE_HOME)
    parts = rel.parts
    if parts[:2] == ("ros2_ws", "install") and parts[3] == "share" and parts[4] == parts[2]:
        return ROOT / "packages" / parts[2] / Path(*parts[5:])
    return ROOT / rel


def test_image_is_ros2_jazzy():
    froms = [args for word, args in instructions() if word == "FROM"]
    assert froms == ["ros:jazzy-ros-base"]


def test_every_copied_path_exists_and_is_in_the_context():
    ignored = dockerignore()
    copies = [shlex.split(args) for word, args in instructions() if word == "COPY"]
    assert copies
    for args in copies:
        sources = [a for a in args[:-1] if not a.startswith("--")]
        assert sources, args
        for src in sources:
            assert (ROOT / src).exists(), f"COPY {src}: no such path in the build context"
            rel = src.rstrip("/")
            hit = [p for p in ignored if fnmatch.fnmatch(rel, p) or rel.startswith(p + "/")]
            assert not hit, f"COPY {src} is excluded by .dockerignore {hit}"


def test_install_step_is_the_one_ci_runs():
    """``make install`` is the image's only project install; CI reaches it via make test."""
    runs = [args for word, args in instructions() if word == "RUN"]
    assert sum("make install" in r for r in runs) == 1
    assert not [r for r in runs if re.search(r"\bpip3? install\b", r)], "install only via make"
    assert "make test" in (ROOT / ".ci" / "run").read_text()
    makefile = (ROOT / "Makefile").read_text()
    assert re.search(r"^test: install\b", makefile, re.M)
    assert re.search(r"^install: ", makefile, re.M)
    workdir = [args for word, args in instructions() if word == "WORKDIR"]
    assert workdir == [IMAGE_HOME]


def test_workspace_is_built_with_the_venv_colcon():
    runs = [args for word, args in instructions() if word == "RUN"]
    assert any("cd ros2_ws" in r and "../.venv/bin/colcon build" in r for r in runs)


def test_entrypoint_is_valid_and_sources_the_workspace():
    entry = [args for word, args in instructions() if word == "ENTRYPOINT"]
    assert entry == ['["/usr/local/bin/ilc-entrypoint"]']
    assert "COPY docker/entrypoint.sh /usr/local/bin/ilc-entrypoint" in (
        DOCKER / "Dockerfile").read_text()
    script = DOCKER / "entrypoint.sh"
    assert os.access(script, os.X_OK)
    subprocess.run(["bash", "-n", str(script)], check=True, timeout=10)
    text = script.read_text()
    assert 'source "$ILC_HOME/ros2_ws/install/setup.bash"' in text
    assert 'exec "$@"' in text


def test_compose_runs_the_four_nodes_on_one_bridge_network():
    doc = compose()
    services = doc["services"]
    assert set(NODE_SERVICES) <= set(services)
    assert doc["networks"]["ros"]["driver"] == "bridge"
    domains = set()
    for name in NODE_SERVICES:
        svc = services[name]
        assert svc["networks"] == ["ros"], name
        env = svc["environment"]
        assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET", name
        domains.add(env["ROS_DOMAIN_ID"])
        assert svc["stop_signal"] == "SIGINT", name
        build = svc["build"]
        assert (DOCKER / build["context"]).resolve() == ROOT
        assert (ROOT / build["dockerfile"]).is_file()
    assert len(domains) == 1, f"services on different domains: {domains}"


@pytest.mark.parametrize("service", sorted(NODE_SERVICES))
def test_compose_command_is_the_installed_executable(service):
    """install/<pkg>/lib/<pkg>/<exe> --ros-args ... --params-file <scenario> -p use_sim_time."""
    package, exe = NODE_SERVICES[service]
    cmd = [with_defaults(c) for c in compose()["services"][service]["command"]]
    assert cmd[0] == f"{IMAGE_HOME}/ros2_ws/install/{package}/lib/{package}/{exe}"
    dist = importlib.metadata.distribution(package)
    assert exe in {ep.name for ep in dist.entry_points.select(group="console_scripts")}, \
        f"{package} declares no console script {exe} (packages/{package}/setup.py)"
    assert cmd[1 + POSITIONALS.get(exe, 0)] == "--ros-args"
    params = cmd[cmd.index("--params-file") + 1]
    assert in_repo(params).is_file(), f"{service}: params file {params} has no source"
    assert "use_sim_time:=true" in cmd
    assert f"__node:={service if service != 'recorder' else 'ilc_recorder'}" in cmd


def test_recorder_writes_mcap_to_a_named_volume():
    doc = compose()
    recorder = doc["services"]["recorder"]
    (mount,) = recorder["volumes"]
    volume, target = mount.split(":")[:2]
    assert volume in doc["volumes"], f"{volume} is not a named volume"
    out = recorder["command"][1]  # ilc-record OUTPUT_DIR
    assert Path(out).is_relative_to(target), f"output_dir {out} is outside the volume {target}"
