"""ROS type names of generated message classes (imports no ROS package)."""

from __future__ import annotations


class MessageTypeError(LookupError):
    """A message type name that cannot be resolved (bad name, package or type not installed)."""


def type_name_of(msg_class: type) -> str:
    """``pkg/msg/Type`` of a generated rosidl message class (module ``pkg.msg._type``)."""
    module = msg_class.__module__.split(".")
    if len(module) < 2 or module[1] != "msg":
        raise MessageTypeError(f"{msg_class!r} is not a rosidl message class")
    return f"{module[0]}/msg/{msg_class.__name__}"
