"""Robot description files (URDF or MJCF) into a pinocchio model of the controlled joints.

Vendor URDFs load as they are: ``package://`` and relative mesh paths, mesh formats MuJoCo cannot
read and xacro leftovers in names do not matter, because only kinematics and inertias are read
(``pinocchio.buildModelFromUrdf`` builds no geometry). A description may be given as a file path
or as a ``package://<package>/<path>`` URI, resolved against the ROS share directories
(``AMENT_PREFIX_PATH``, ``ROS_PACKAGE_PATH``) and the ``cmeel.prefix/share`` of the Python
environment (where the ``example-robot-data`` wheel puts its robots);
``package://robot_path/...`` (any importable Python package) is the package's own directory.

Joint selection: ``joints`` (default every movable joint) are the controlled joints; every other
joint is locked at its ``locked_positions`` value (rad or m; default 0) with
``pinocchio.buildReducedModel``, which merges the locked links' inertias into their parents, so
the nominal model and the plant built from it (``robot_sim.mjcf_from_model``) agree.
"""

from __future__ import annotations

import importlib.util
import os
import site
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pinocchio as pin


class DescriptionError(ValueError):
    """A robot description cannot be found, read or reduced to the selected joints."""


PACKAGE_SCHEME = "package://"


def share_dirs() -> list[Path]:
    """Directories that hold ROS-style packages (``<dir>/<package>/...``), in search order."""
    dirs: list[Path] = []
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if entry:
            dirs.append(Path(entry))
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share")
    roots = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    roots.update(getattr(site, "getsitepackages", list)())
    for root in sorted(roots):
        dirs.append(Path(root) / "cmeel.prefix" / "share")
    dirs.append(Path(sys.prefix) / "share")
    return [d for d in dirs if d.is_dir()]


def resolve_package_uri(uri: str) -> Path:
    """File of a ``package://<package>/<path>`` URI; DescriptionError names the searched dirs."""
    rest = uri[len(PACKAGE_SCHEME):]
    package, _, relative = rest.partition("/")
    if not package or not relative:
        raise DescriptionError(f"'{uri}' is not a package://<package>/<path> URI")
    searched = share_dirs()
    spec = importlib.util.find_spec(package) if package.isidentifier() else None
    if spec is not None and spec.submodule_search_locations:  # a Python package's own files
        searched = [Path(p) for p in spec.submodule_search_locations] + searched
        for d in spec.submodule_search_locations:
            if (Path(d) / relative).is_file():
                return Path(d) / relative
    for d in searched:
        cand = d / package / relative
        if cand.is_file():
            return cand
    raise DescriptionError(f"'{uri}': package '{package}' has no file '{relative}' in "
                           f"{[str(d) for d in searched]}")


#: Position range given to a URDF continuous joint read as a revolute one, rad.
CONTINUOUS_RANGE = 1.0e4


def urdf_for_pinocchio(path: Path) -> str | None:
    """The URDF text as the planner needs it, or None when the file is fine as it is: every
    ``continuous`` joint made ``revolute`` of range +-:data:`CONTINUOUS_RANGE` (one coordinate
    per joint; pinocchio models a continuous joint by (cos, sin)), and a link named like a
    joint renamed ``<name>_link`` (pinocchio cannot lock a joint whose name a link shares)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(str(path)).getroot()
    except ET.ParseError as e:
        raise DescriptionError(f"{path}: not readable XML: {e}") from None
    changed = False
    for j in root.iter("joint"):
        if j.get("type") != "continuous":
            continue
        j.set("type", "revolute")
        lim = j.find("limit")
        if lim is None:
            lim = ET.SubElement(j, "limit")
        lim.set("lower", str(-CONTINUOUS_RANGE))
        lim.set("upper", str(CONTINUOUS_RANGE))
        changed = True
    joint_names = {j.get("name") for j in root.iter("joint")}
    clash = {lk.get("name") for lk in root.iter("link")} & joint_names
    for lk in root.iter("link"):
        if lk.get("name") in clash:
            lk.set("name", lk.get("name") + "_link")
    for j in root.iter("joint"):
        for tag in ("parent", "child"):
            e = j.find(tag)
            if e is not None and e.get("link") in clash:
                e.set("link", e.get("link") + "_link")
    changed = changed or bool(clash)
    return ET.tostring(root, encoding="unicode") if changed else None


def read_full_model(path: Path) -> pin.Model:
    """Fixed-base pinocchio model of every joint of a URDF (``.urdf``) or MJCF (``.xml``) file
    (URDF continuous joints as unlimited revolute ones: :func:`urdf_for_pinocchio`)."""
    suffix = path.suffix.lower()
    try:
        if suffix == ".urdf":
            text = urdf_for_pinocchio(path)
            if text is not None:
                return pin.buildModelFromXML(text)
            return pin.buildModelFromUrdf(str(path))
        if suffix == ".xml":
            return pin.buildModelFromMJCF(str(path))
    except (RuntimeError, ValueError) as e:
        raise DescriptionError(f"{path}: pinocchio cannot read it: {e}") from None
    raise DescriptionError(f"{path}: unknown robot description type '{path.suffix}' "
                           "(use .urdf or .xml)")


def movable_joints(model: pin.Model) -> tuple[str, ...]:
    """Names of the model's joints with at least one degree of freedom, in model order."""
    return tuple(model.names[j] for j in range(1, model.njoints) if model.joints[j].nv > 0)


def chain_tip(model: pin.Model) -> str:
    """Name of the link at the tip of the controlled chain: the body frame of the last joint
    that moves (the deepest joint of the reduced model; the frame at the joint's origin, e.g.
    ``wrist_3_link``, ``panda_link7``). The payload defaults attach there."""
    depth = [0] * model.njoints
    for j in range(1, model.njoints):
        depth[j] = depth[model.parents[j]] + 1
    last = max(range(1, model.njoints), key=lambda j: (depth[j], j)) if model.njoints > 1 else 0
    bodies = [f for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == last]
    if not bodies:
        raise DescriptionError(f"joint '{model.names[last]}' carries no link (no body frame)")
    at_joint = [f for f in bodies if f.placement.isIdentity(1e-12)]
    return (at_joint or bodies)[0].name


def body_names(model: pin.Model) -> tuple[str, ...]:
    """Names of the model's body frames (links), in model order."""
    return tuple(f.name for f in model.frames if f.type == pin.FrameType.BODY)


def parse_joint_list(value: str | list | tuple | None) -> tuple[str, ...]:
    """Joint names from a list or a comma/whitespace separated string ('' or None: none)."""
    if value is None:
        return ()
    if isinstance(value, str):
        return tuple(x for x in value.replace(",", " ").split() if x)
    return tuple(str(x) for x in value)


def locked_values(locked: tuple[str, ...], positions: list | tuple | np.ndarray | None,
                  source: str) -> dict[str, float]:
    """``{joint: position}`` for the ``locked`` joints: none/[] -> 0, one value -> all, else one
    per locked joint in model order."""
    vals = np.asarray([] if positions is None else positions, dtype=float).ravel()
    if vals.size == 0:
        vals = np.zeros(len(locked))
    elif vals.size == 1:
        vals = np.full(len(locked), float(vals[0]))
    elif vals.size != len(locked):
        raise DescriptionError(f"{source}: robot.locked_positions has {vals.size} values but "
                               f"{len(locked)} joint(s) are locked {list(locked)} (give one "
                               "value, or one per locked joint in model order)")
    if not np.isfinite(vals).all():
        raise DescriptionError(f"{source}: robot.locked_positions has non-finite values")
    return dict(zip(locked, vals.tolist()))


def select_joints(model: pin.Model, joints: tuple[str, ...], locked_positions, source: str
                  ) -> tuple[pin.Model, dict[str, float]]:
    """``model`` reduced to ``joints`` (empty: all movable), the others locked.

    Returns the reduced model and ``{locked joint: position}``. Raises DescriptionError naming
    an unknown joint (with the known ones), a repeated one, or a locked position outside the
    joint's range.
    """
    movable = movable_joints(model)
    selected = joints or movable
    unknown = [j for j in selected if j not in movable]
    if unknown:
        raise DescriptionError(f"{source}: robot.joints names {unknown}, which are not movable "
                               f"joints of the description (movable: {list(movable)})")
    if len(set(selected)) != len(selected):
        raise DescriptionError(f"{source}: robot.joints repeats a joint: {list(selected)}")
    locked = tuple(j for j in movable if j not in selected)
    values = locked_values(locked, locked_positions, source)
    if not locked:
        if tuple(selected) != movable:
            raise DescriptionError(f"{source}: robot.joints must list the joints in the "
                                   f"description's order {list(movable)}")
        return model, values
    q = pin.neutral(model)
    ids = []
    for name, value in values.items():
        jid = model.getJointId(name)
        jm = model.joints[jid]
        lo, hi = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
        if jm.nq == 1 and np.isfinite(lo) and np.isfinite(hi) and not lo <= value <= hi:
            raise DescriptionError(f"{source}: locked position {value:g} of joint '{name}' is "
                                   f"outside its range [{lo:g}, {hi:g}]")
        if jm.nq == 1:
            q[jm.idx_q] = value
        elif jm.nq == 2:  # continuous joint: (cos, sin)
            q[jm.idx_q:jm.idx_q + 2] = (np.cos(value), np.sin(value))
        else:
            raise DescriptionError(f"{source}: joint '{name}' ({jm.shortname()}) cannot be "
                                   "locked at a scalar position")
        ids.append(jid)
    reduced = pin.buildReducedModel(model, ids, q)
    kept = tuple(reduced.names[1:])
    if kept != tuple(selected):
        raise DescriptionError(f"{source}: robot.joints must list the joints in the "
                               f"description's order {list(kept)}")
    return reduced, values


def load_description(path: Path, joints: tuple[str, ...] = (), locked_positions=None
                     ) -> tuple[pin.Model, dict[str, float]]:
    """Pinocchio model of ``path`` reduced to ``joints``, and the locked positions.

    Raises DescriptionError unless the result is a fixed-base arm of 1-DOF joints.
    """
    full = read_full_model(path)
    model, locked = select_joints(full, tuple(joints), locked_positions, str(path))
    if model.nq != model.nv or any(model.joints[j].nv != 1 for j in range(1, model.njoints)):
        raise DescriptionError(
            f"{path.name}: only fixed-base arms with revolute/prismatic joints are supported "
            f"(nq={model.nq}, nv={model.nv}; joints {list(model.names[1:])})")
    return model, locked
