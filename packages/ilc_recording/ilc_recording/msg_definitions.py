"""ROS 2 message types by name: Python class, full ``ros2msg`` definition text and RIHS01 hash.

Type names are ``pkg/msg/Type``. Definitions come from the ``.msg`` files in the package share
directories (``<prefix>/share/<pkg>/msg/<Type>.msg``), found with ``ament_index_python`` on
``AMENT_PREFIX_PATH``; when that variable is unset, the running interpreter's prefix (the venv,
where the ROS wheels install their share directories) is searched too.

The full definition is the root ``.msg`` text followed by every dependency, each introduced by a
line of 80 ``=`` and ``MSG: pkg/Type``, depth first in sorted order, each type once: the text the
rosbag2 MCAP storage plugin writes as schema data (encoding ``ros2msg``).

The type hash (``RIHS01_<sha256 hex>``, what rosbag2 writes as ``topic_type_hash``) is read from
the ``<Type>.json`` type description that rosidl installs next to the ``.msg`` file.
"""

from __future__ import annotations

import importlib
import json
import re
import sys
from functools import cache
from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from ilc_ros_common.msg_types import MessageTypeError, type_name_of

__all__ = ["MessageTypeError", "full_definition", "message_class", "msg_text",
           "normalize_type_name", "split_type_name", "type_hash", "type_name_of"]

DEFINITION_SEPARATOR = "=" * 80
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
})
_TYPE_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)$")
_FIELD_TYPE = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_/]*)")


def split_type_name(type_name: str) -> tuple[str, str]:
    """``(package, Type)`` of ``pkg/msg/Type`` or ``pkg/Type``; raises MessageTypeError."""
    m = _TYPE_NAME.match(type_name)
    if m is None:
        raise MessageTypeError(f"message type name '{type_name}' is not of the form pkg/msg/Type")
    return m.group(1), m.group(2)


def normalize_type_name(type_name: str) -> str:
    """``pkg/msg/Type`` of ``pkg/Type`` or ``pkg/msg/Type``."""
    pkg, name = split_type_name(type_name)
    return f"{pkg}/msg/{name}"


@cache
def message_class(type_name: str) -> type:
    """Generated Python class of ``pkg/msg/Type``; raises MessageTypeError if not installed."""
    pkg, name = split_type_name(type_name)
    try:
        module = importlib.import_module(f"{pkg}.msg")
    except ImportError as exc:
        raise MessageTypeError(f"message package '{pkg}' of '{type_name}' is not installed "
                               f"({exc})") from None
    try:
        return getattr(module, name)
    except AttributeError:
        raise MessageTypeError(f"package '{pkg}' has no message '{name}'") from None


@cache
def share_directory(pkg: str) -> Path:
    """Share directory of ``pkg`` (ament index, else ``<sys.prefix>/share/<pkg>``)."""
    try:
        return Path(get_package_share_directory(pkg))
    except (PackageNotFoundError, OSError, ValueError):
        pass
    candidate = Path(sys.prefix) / "share" / pkg
    if candidate.is_dir():
        return candidate
    raise MessageTypeError(f"package '{pkg}' not found on AMENT_PREFIX_PATH or in "
                           f"{Path(sys.prefix) / 'share'}")


def _msg_file(type_name: str, suffix: str) -> Path:
    pkg, name = split_type_name(type_name)
    path = share_directory(pkg) / "msg" / f"{name}{suffix}"
    if not path.is_file():
        raise MessageTypeError(f"no {suffix} file for '{type_name}' (looked for {path})")
    return path


def msg_dependencies(text: str, package: str) -> list[str]:
    """Sorted non-primitive field types of a ``.msg`` text as ``pkg/Type`` (relative types get
    ``package``). Comments, constants' values and array/bound suffixes are ignored."""
    deps: set[str] = set()
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        m = _FIELD_TYPE.match(line)
        if m is None:
            continue
        base = m.group(1)
        if base in PRIMITIVE_TYPES:
            continue
        deps.add(base if "/" in base else f"{package}/{base}")
    return sorted(deps)


@cache
def msg_text(type_name: str) -> str:
    """Text of the ``.msg`` file of ``type_name``."""
    return _msg_file(type_name, ".msg").read_text()


@cache
def full_definition(type_name: str) -> str:
    """Full ``ros2msg`` definition of ``type_name`` with all dependent definitions (see module
    docstring); raises MessageTypeError when a definition is missing."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth > 50:
            raise MessageTypeError(f"message definition of '{type_name}' nests too deeply")
        pkg, _ = split_type_name(name)
        text = msg_text(name)
        out = text
        for dep in msg_dependencies(text, pkg):
            key = normalize_type_name(dep)
            if key in seen:
                continue
            seen.add(key)
            out += f"\n{DEFINITION_SEPARATOR}\nMSG: {dep}\n" + append(dep, depth + 1)
        return out

    return append(normalize_type_name(type_name), 0)


@cache
def type_hash(type_name: str) -> str | None:
    """RIHS01 type hash of ``type_name`` from its installed type description, None if absent."""
    name = normalize_type_name(type_name)
    try:
        path = _msg_file(name, ".json")
    except MessageTypeError:
        return None
    for entry in json.loads(path.read_text()).get("type_hashes", []):
        if entry.get("type_name") == name:
            return str(entry["hash_string"])
    return None
