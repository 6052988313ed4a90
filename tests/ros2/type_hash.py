"""RIHS01 type hashes by an independent implementation (PyPI's
ros2-pyterfaces), one `name hash` line per type named on the command line.

The types it ships come from its own reimplementation of ROS 2's
interfaces; `rmw_dds_common`'s are written here from their published
definitions (Iron and later: a 16-octet Gid), and so is control_msgs'
JointCommand."""

import importlib
import sys

from ros2_pyterfaces.core import Array, BoundedString, Sequence, hash_rihs01

GID = {"__typename": "rmw_dds_common/msg/Gid", "data": Array("uint8", 16)}
NODE = {
    "__typename": "rmw_dds_common/msg/NodeEntitiesInfo",
    "node_namespace": BoundedString(256),
    "node_name": BoundedString(256),
    "reader_gid_seq": Sequence(GID),
    "writer_gid_seq": Sequence(GID),
}
PARTICIPANT = {
    "__typename": "rmw_dds_common/msg/ParticipantEntitiesInfo",
    "gid": GID,
    "node_entities_info_seq": Sequence(NODE),
}
# control_msgs/msg/JointCommand (control_msgs, 2026), which the package
# does not ship.
from ros2_pyterfaces.core.std_msgs.msg import Header

JOINT_COMMAND = {
    "__typename": "control_msgs/msg/JointCommand",
    "header": Header,
    "joint_names": Sequence("string"),
    "interface_name": "string",
    "values": Sequence("float64"),
}
OWN = {s["__typename"]: s for s in (GID, NODE, PARTICIPANT, JOINT_COMMAND)}


def schema(name):
    if name in OWN:
        return OWN[name]
    pkg, kind, ty = name.split("/")
    return getattr(importlib.import_module(f"ros2_pyterfaces.core.{pkg}.{kind}"), ty)


for name in sys.argv[1:]:
    print(name, hash_rihs01(schema(name)))
