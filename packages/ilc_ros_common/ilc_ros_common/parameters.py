"""Declare a node's parameters from :class:`robot_path.params.ParamSpec` lists, with descriptors."""

from __future__ import annotations

import difflib
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node
from robot_path.params import ParamSpec

_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING}


def _ros_type(default: Any) -> int:
    if isinstance(default, (list, tuple)):
        return ParameterType.PARAMETER_DOUBLE_ARRAY
    return _TYPES[type(default)]


def declare_specs(node: Node, *spec_lists: tuple[ParamSpec, ...]) -> dict[str, Any]:
    """Declare every spec on ``node`` (read-only descriptors) and return the flat values.

    Integer values given for double parameters in a params file are accepted (ROS is strict).
    """
    out: dict[str, Any] = {}
    for specs in spec_lists:
        for spec in specs:
            if node.has_parameter(spec.name):
                out[spec.name] = node.get_parameter(spec.name).value
                continue
            default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
            if isinstance(default, list):
                default = [float(x) for x in default]
            desc = ParameterDescriptor(description=spec.description, type=_ros_type(default),
                                       read_only=True,
                                       # a string may also be given as a list of strings
                                       dynamic_typing=isinstance(default, (float, str)))
            param = node.declare_parameter(spec.name, default, desc)
            value = param.value
            out[spec.name] = list(value) if isinstance(value, (list, tuple)) or hasattr(
                value, "tolist") else value
    warn_misspelled(node)
    return out


def warn_misspelled(node: Node) -> list[str]:
    """Warn about overrides (params file, ``-p``) that look like a misspelled declared parameter.

    ROS ignores undeclared parameters silently, and every node gets the whole scenario file, so
    only names very close (difflib ratio >= 0.85) to one this node declares are reported; the
    experiment runner checks the file against every node's names before it starts them.
    Returns the warnings.
    """
    declared = list(node._parameters)
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    out = []
    for name in overrides:
        if name in declared:
            continue
        match = difflib.get_close_matches(name, declared, n=1, cutoff=0.85)
        if match:
            out.append(f"parameter '{name}' is not declared and is ignored; did you mean "
                       f"'{match[0]}'?")
            node.get_logger().warn(out[-1])
    return out
