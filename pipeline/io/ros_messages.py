"""ROS 2 message types without ROS: definition texts, the typestore, re-encoding as ROS 2 CDR.

An MCAP file of the ``ros2`` profile stores, for each schema, the message definition in the
``ros2msg`` encoding: the type's .msg body, then for every nested type a line of 80 ``=``, a line
``MSG: pkg/Name`` (no ``/msg/``) and that type's body. The ``rosbags`` package ships the ROS 2
Humble types and generates these texts, and it reads and re-encodes ROS 1/ROS 2 bags. Its APIs
have changed between releases, so the pipeline touches its type system only through this module:
if rosbags changes, this is the one file to adapt.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

__all__ = [
    "MSGDEF_SEPARATOR",
    "STANDARD_TYPES",
    "Typestore",
    "UnsupportedTypeError",
    "cdr_converter",
    "definition_text",
    "message_definition",
    "new_ros2_typestore",
    "ros2_typestore",
]

#: The line between the sections of a ``ros2msg`` definition text.
MSGDEF_SEPARATOR = "=" * 80
#: The types the pipeline writes itself (see ``mcap_writer``).
STANDARD_TYPES: tuple[str, ...] = (
    "sensor_msgs/msg/LaserScan",
    "geometry_msgs/msg/Twist",
    "geometry_msgs/msg/TwistStamped",
    "nav_msgs/msg/Odometry",
    "geometry_msgs/msg/PoseArray",
)
_DISTRO = Stores.ROS2_HUMBLE
_HEADER = "std_msgs/msg/Header"


class UnsupportedTypeError(ValueError):
    """A message type that cannot be expressed as a ROS 2 type."""


@cache
def ros2_typestore() -> Typestore:
    """The shared ROS 2 Humble typestore. Read only: extend a ``new_ros2_typestore()`` instead."""
    return get_typestore(_DISTRO)


def new_ros2_typestore() -> Typestore:
    """A private ROS 2 Humble typestore that may be extended with types read from a bag."""
    return get_typestore(_DISTRO)


def _check_definition(text: str, msgtype: str) -> str:
    """Check a generated text has the ``ros2msg`` layout; rosbags' output format is not an API."""
    sections = text.split(MSGDEF_SEPARATOR + "\n")
    if not sections[0].strip() or sections[0].startswith("MSG: "):
        raise UnsupportedTypeError(f"{msgtype}: definition text does not start with its body")
    for section in sections[1:]:
        header = section.split("\n", 1)[0]
        if not header.startswith("MSG: ") or "/msg/" in header or header.count("/") != 1:
            raise UnsupportedTypeError(f"{msgtype}: bad section header {header!r} in definition")
    return text


def definition_text(store: Typestore, msgtype: str) -> str:
    """The ``ros2msg`` definition text of ``msgtype`` (``pkg/msg/Name``) in ``store``."""
    if msgtype not in store.fielddefs:
        raise UnsupportedTypeError(f"unknown message type {msgtype!r}")
    text, _ = store.generate_msgdef(msgtype, ros_version=2)
    return _check_definition(text, msgtype)


@cache
def message_definition(msgtype: str) -> str:
    """The ``ros2msg`` definition text of a ROS 2 Humble type, e.g. ``nav_msgs/msg/Odometry``."""
    return definition_text(ros2_typestore(), msgtype)


# --- re-encoding messages read from a bag as ROS 2 CDR ------------------------------------------

_NP_DTYPE = {"byte": "uint8", "char": "uint8", "bool": "bool"}


def _fields(store: Typestore, msgtype: str) -> list[tuple[str, Any]]:
    return store.fielddefs[msgtype][1]


def _compatible(src: Typestore, dst: Typestore, src_t: str, dst_t: str, seen: dict) -> bool:
    """Whether a ``src_t`` object already serialises as ``dst_t``: every ``dst_t`` field is in
    ``src_t`` with the same type (extra source fields, like ROS 1's ``Header.seq``, are ignored:
    the serialiser reads attributes by name)."""
    key = (src_t, dst_t)
    if key not in seen:
        seen[key] = True  # assume so while recursing (types are not recursive in ROS)
        have = dict(_fields(src, src_t))
        seen[key] = all(
            name in have and _same_desc(src, dst, have[name], desc, seen)
            for name, desc in _fields(dst, dst_t)
        )
    return seen[key]


def _same_desc(src: Typestore, dst: Typestore, a: Any, b: Any, seen: dict) -> bool:
    if a[0] != b[0]:
        return False
    if b[0] == Nodetype.BASE:
        return a == b
    if b[0] == Nodetype.NAME:
        return _compatible(src, dst, a[1], b[1], seen)
    (sub_a, n_a), (sub_b, n_b) = a[1], b[1]  # ARRAY / SEQUENCE: element type and length
    return n_a == n_b and _same_desc(src, dst, sub_a, sub_b, seen)


def _default(dst: Typestore, desc: Any) -> Any:
    """The zero value of a field: 0, '', an empty sequence, a zero array, a default message."""
    kind, arg = desc
    if kind == Nodetype.BASE:
        return "" if arg[0] == "string" else 0
    if kind == Nodetype.NAME:
        return dst.types[arg](*[_default(dst, d) for _, d in _fields(dst, arg)])
    (sub_kind, sub_arg), size = arg
    size = size if kind == Nodetype.ARRAY else 0
    if sub_kind == Nodetype.BASE and sub_arg[0] != "string":
        return np.zeros(size, dtype=_NP_DTYPE.get(sub_arg[0], sub_arg[0]))
    return [_default(dst, (sub_kind, sub_arg)) for _ in range(size)]


def _migrate(src: Typestore, dst: Typestore, value: Any, a: Any, b: Any, seen: dict) -> Any:
    """Convert one field value of source type ``a`` to destination type ``b``; fields that are
    missing or of another kind get ``b``'s zero value (as ``rosbags-convert`` does)."""
    if a[0] != b[0]:
        return _default(dst, b)
    if b[0] == Nodetype.BASE:
        return value if (a[1][0] == "string") == (b[1][0] == "string") else _default(dst, b)
    if b[0] == Nodetype.NAME:
        if _compatible(src, dst, a[1], b[1], seen):
            return value
        have = dict(_fields(src, a[1]))
        return dst.types[b[1]](*[
            _migrate(src, dst, getattr(value, name), have[name], desc, seen)
            if name in have else _default(dst, desc)
            for name, desc in _fields(dst, b[1])
        ])
    (sub_a, _), (sub_b, size) = a[1], b[1]
    if sub_a[0] != sub_b[0]:
        return _default(dst, b)
    if sub_b[0] == Nodetype.BASE and sub_b[1][0] != "string":
        out = np.asarray(value).astype(_NP_DTYPE.get(sub_b[1][0], sub_b[1][0]))
        if b[0] == Nodetype.ARRAY and len(out) != size:
            out = np.resize(out, size) if len(out) else np.zeros(size, out.dtype)
        return out
    items = [_migrate(src, dst, item, sub_a, sub_b, seen) for item in value]
    if b[0] == Nodetype.ARRAY and len(items) != size:
        default = _default(dst, b)
        items = (items + default[len(items):])[:size]
    return items


def _ensure_type(src: Typestore, dst: Typestore, src_t: str, dst_t: str) -> None:
    """Register ``dst_t`` in ``dst`` from the source's own definition, if ``dst`` lacks it.

    Nested types ``dst`` already knows (``std_msgs/Header`` above all, whose ROS 1 form has a
    ``seq`` field) keep their ROS 2 definitions; values are migrated to them field by field.
    """
    if dst_t in dst.fielddefs:
        return
    if src_t not in src.fielddefs:
        raise UnsupportedTypeError(f"neither ROS 2 Humble nor the bag defines {src_t}")
    try:
        text, _ = src.generate_msgdef(src_t, ros_version=2)
        types = get_types_from_msg(text, dst_t)
        dst.register({k: v for k, v in types.items() if k not in dst.fielddefs})
    except Exception as err:  # rosbags raises several error types here
        raise UnsupportedTypeError(f"{src_t}: cannot register its definition: {err}") from err


def cdr_converter(
    src: Typestore, dst: Typestore, src_t: str, dst_t: str, *, ros1: bool
) -> tuple[Callable[[bytes | memoryview], bytes], bool]:
    """Return (convert, migrated): ``convert`` turns a raw ``src_t`` message (ROS 1 wire format
    if ``ros1``, else CDR) into little-endian ROS 2 CDR of ``dst_t`` as ``dst`` defines it.

    ``migrated`` is True when the field lists differ (e.g. ROS 1 ``visualization_msgs/Marker``
    lacks Humble's texture fields): values are then copied by field name, new fields zeroed.
    Raises ``UnsupportedTypeError`` if ``dst_t`` is unknown and cannot be registered.
    """
    _ensure_type(src, dst, src_t, dst_t)
    seen: dict = {}
    desc_a, desc_b = (Nodetype.NAME, src_t), (Nodetype.NAME, dst_t)
    migrated = not _compatible(src, dst, src_t, dst_t, seen)
    deserialize = src.deserialize_ros1 if ros1 else src.deserialize_cdr

    def convert(raw: bytes | memoryview) -> bytes:
        msg = deserialize(raw, src_t)
        if migrated:
            msg = _migrate(src, dst, msg, desc_a, desc_b, seen)
        return bytes(dst.serialize_cdr(msg, dst_t, little_endian=True))

    return convert, migrated
