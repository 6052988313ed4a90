"""The ROS 2 tests' peer: Eclipse Cyclone DDS (its Python binding), as a
lab's ROS 2 nodes would be on the wire.

  publish REC.mcap   publishes a recorded session's lab topics (joint
                     states, commands, insoles, cuffs, the lab's phase) at
                     their recorded times, with the IDL types of the ROS 2
                     messages, after waiting for a subscriber on each topic.

Options of `publish` make the input hostile: --nan-every N (a NaN in every
Nth joint state), --wrong-type TOPIC (a Float64 on that topic instead),
--bad-layout TOPIC (another layout under the Float64MultiArray name),
--vanish-after S (the insole publishers stop after S s), --stop-after S
(every publisher stops after S s), --bad-stamps-every N (every Nth joint
state stamped 30 ms before the last, the next with the last's stamp),
--flood-x K (the
left insole at K times its rate, the same value repeated with new times),
--typehash TOPIC=HASH (that topic's writer announces `typehash=HASH;` in its
USER_DATA, as an rmw since Iron does).

  drive REC.mcap --command-topic T --out F
                     the same, and meanwhile subscribes to T (a
                     Float64MultiArray, as a ros2_control forward command
                     controller does; --command-type sensor_msgs/msg/JointState
                     or control_msgs/msg/JointCommand instead) and writes
                     what it received to F (JSON): when, the values, the
                     names (a layout's labels), the stamp, the interface.

  script REC.mcap --out F
                     writes the lab's messages as lines for the Fast DDS
                     peer (tests/fastdds/peer.cpp), with --skip and
                     --skip-phase as `publish` takes them.

  nodes --out F      reads `ros_discovery_info` (rmw_dds_common's
                     ParticipantEntitiesInfo, Iron's 16-octet Gid) and the
                     builtin endpoint topics until --wait-for NODE appears
                     (or --timeout), and writes to F (JSON) each node with
                     its participant's and endpoints' GUIDs, and each
                     endpoint's topic, type and USER_DATA.

Prints `ready` once every writer has matched a reader, `done N` at the end.
"""

import argparse
import sys
import time
from dataclasses import dataclass, field

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
import cyclonedds.idl.annotations as annotate
from cyclonedds.idl.types import float64, int32, sequence, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic
from cyclonedds.util import duration


@dataclass
@annotate.final
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
@annotate.final
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
@annotate.final
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


@dataclass
@annotate.final
class MultiArrayDimension(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayDimension_"):
    label: str = ""
    size: uint32 = 0
    stride: uint32 = 0


@dataclass
@annotate.final
class MultiArrayLayout(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayLayout_"):
    dim: sequence[MultiArrayDimension] = field(default_factory=list)
    data_offset: uint32 = 0


@dataclass
@annotate.final
class Float64MultiArray(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
    layout: MultiArrayLayout = field(default_factory=MultiArrayLayout)
    data: sequence[float64] = field(default_factory=list)


@dataclass
@annotate.final
class Float64(IdlStruct, typename="std_msgs::msg::dds_::Float64_"):
    data: float64 = 0.0


@dataclass
@annotate.final
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
@annotate.final
class Wrench(IdlStruct, typename="geometry_msgs::msg::dds_::Wrench_"):
    force: Vector3 = field(default_factory=Vector3)
    torque: Vector3 = field(default_factory=Vector3)


@dataclass
@annotate.final
class WrenchStamped(IdlStruct, typename="geometry_msgs::msg::dds_::WrenchStamped_"):
    header: Header = field(default_factory=Header)
    wrench: Wrench = field(default_factory=Wrench)


@dataclass
@annotate.final
class NotMultiArray(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
    """Float64MultiArray's name over another layout: what a lab's node built
    against another version of a message sends."""
    data: float64 = 0.0


TYPES = {
    "sensor_msgs/msg/JointState": JointState,
    "std_msgs/msg/Float64MultiArray": Float64MultiArray,
    "geometry_msgs/msg/WrenchStamped": WrenchStamped,
}

# The lab's topics in an exobench session recording; the rest is exobench's own.
LAB = ("/joint_states", "/exo/torque_command", "/insole/", "/cuff/", "/exo/phase")


def header(h):
    return Header(stamp=Time(sec=h.stamp.sec, nanosec=h.stamp.nanosec), frame_id=h.frame_id)


def convert(schema, m):
    if schema == "sensor_msgs/msg/JointState":
        return JointState(header=header(m.header), name=list(m.name),
                          position=list(m.position), velocity=list(m.velocity),
                          effort=list(m.effort))
    if schema == "std_msgs/msg/Float64MultiArray":
        return Float64MultiArray(data=list(m.data))
    if schema == "geometry_msgs/msg/WrenchStamped":
        f, t = m.wrench.force, m.wrench.torque
        return WrenchStamped(header=header(m.header), wrench=Wrench(
            force=Vector3(f.x, f.y, f.z), torque=Vector3(t.x, t.y, t.z)))
    raise ValueError(schema)


def read(path, skip_phase):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out = []
    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in r.iter_decoded_messages():
            topic = channel.topic
            if not topic.startswith(LAB) or (skip_phase and topic == "/exo/phase"):
                continue
            out.append((message.log_time, topic, schema.name, convert(schema.name, decoded)))
    out.sort(key=lambda x: x[0])
    return out


def qos():
    # As a ROS 2 publisher's default profile on rmw_cyclonedds: reliable,
    # keep last 10, volatile, plain CDR (XCDR1).
    return Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
               Policy.History.KeepLast(10), Policy.Durability.Volatile,
               Policy.DataRepresentation(use_cdrv0_representation=True))


def publish(a, on_ready=None):
    msgs = [m for m in read(a.recording, a.skip_phase) if m[1] not in a.skip]
    dp = DomainParticipant(a.domain)
    writers = {}
    for _, topic, schema, _ in msgs:
        if topic in writers:
            continue
        ty = TYPES[schema]
        if topic == a.wrong_type:
            ty = Float64
        elif topic == a.bad_layout:
            ty = NotMultiArray
        t = Topic(dp, "rt" + topic, ty, qos=qos())
        wq = qos()
        if topic in a.typehash:
            # As an rmw since Iron announces its writer's type.
            wq += Qos(Policy.Userdata(f"typehash={a.typehash[topic]};".encode()))
        writers[topic] = DataWriter(dp, t, qos=wq)
    deadline = time.monotonic() + a.match_timeout
    # A writer of another type than the reader's never matches it.
    waited = {t: w for t, w in writers.items() if t != a.wrong_type}
    while any(len(w.get_matched_subscriptions()) == 0 for w in waited.values()):
        if time.monotonic() > deadline:
            missing = [t for t, w in waited.items() if not w.get_matched_subscriptions()]
            print("no subscriber on " + ", ".join(missing), flush=True)
            sys.exit(2)
        time.sleep(0.02)
    print("ready", flush=True)
    if on_ready:
        on_ready(dp)
    # A moment for the reader's side of the match (its proxies of our
    # writers), so the first messages are not lost to discovery.
    time.sleep(a.settle)
    t0 = msgs[0][0]
    start = time.monotonic()
    wall = time.time()
    sent = 0
    js = 0
    last_stamp = time.time_ns()
    for ns, topic, schema, m in msgs:
        at = start + (ns - t0) * 1e-9 / a.speed
        if a.stop_after is not None and (ns - t0) * 1e-9 > a.stop_after:
            break
        gone = a.vanish_after is not None and (ns - t0) * 1e-9 > a.vanish_after
        if gone and topic.startswith("/insole/"):
            continue
        now = time.monotonic()
        if at > now:
            time.sleep(at - now)
        if topic == a.wrong_type:
            m = Float64(data=1.0)
        elif topic == a.bad_layout:
            m = NotMultiArray(data=m.data[-1])
        if topic == "/joint_states":
            js += 1
            if a.nan_every and js % a.nan_every == 0:
                m.position[0] = float("nan")
        if topic == "/joint_states" and a.bad_stamps_every:
            # Every joint state stamped by hand: every Nth 30 ms before the
            # last (out of order), the one after it with the last's stamp
            # again (duplicated).
            k = js % a.bad_stamps_every
            if k == 0:
                writers[topic].write(m, timestamp=last_stamp - 30_000_000)
            elif k == 1 and js > 1:
                writers[topic].write(m, timestamp=last_stamp)
            else:
                last_stamp = time.time_ns()
                writers[topic].write(m, timestamp=last_stamp)
        else:
            writers[topic].write(m)
        sent += 1
        if a.flood_x and topic == "/insole/left":
            # K-1 more copies at once, each stamped anew: K times the rate,
            # in bursts (Python cannot pace 10 kHz), without slowing the
            # other topics' schedule.
            for _ in range(a.flood_x - 1):
                writers[topic].write(m)
                sent += 1
    ended = time.time()
    took = time.monotonic() - start
    time.sleep(0.2)
    print(f"done {sent} in {took:.3f} s", flush=True)
    print("foreign publications: " + (", ".join(foreign_publications(dp)) or "none"), flush=True)
    return ended


def foreign_publications(dp):
    """The ROS 2 topics others publish on the domain, by discovery."""
    from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication
    r = BuiltinDataReader(dp, BuiltinTopicDcpsPublication)
    time.sleep(0.1)
    mine = str(dp.guid)
    return sorted({e.topic_name for e in r.read(N=10000)
                   if str(e.participant_key) != mine and e.topic_name.startswith("rt/")})


def drive(a):
    """Publishes the state and records every command on the command topic."""
    import json
    import threading
    from cyclonedds.sub import DataReader
    from cyclonedds.core import Listener
    got = []
    lock = threading.Lock()

    @dataclass
    @annotate.final
    class JointCommand(IdlStruct, typename="control_msgs::msg::dds_::JointCommand_"):
        header: Header = field(default_factory=Header)
        joint_names: sequence[str] = field(default_factory=list)
        interface_name: str = ""
        values: sequence[float64] = field(default_factory=list)

    def entry(s):
        """(values, names or the layout's labels, stamp ns, interface), or
        None for the invalid sample a writer that left sends."""
        stamp = lambda h: h.stamp.sec * 1_000_000_000 + h.stamp.nanosec
        if hasattr(s, "layout"):
            return list(s.data), [d.label for d in s.layout.dim], None, None
        if hasattr(s, "effort"):
            return list(s.effort), list(s.name), stamp(s.header), None
        if hasattr(s, "values"):
            return list(s.values), list(s.joint_names), stamp(s.header), s.interface_name
        return None

    class OnData(Listener):
        def on_data_available(self, reader):
            for s in reader.take(N=1000):
                e = entry(s)
                if e is not None:
                    with lock:
                        got.append((time.time(),) + e)

    keep = {}

    def subscribe(dp):
        # As a forward command controller subscribes: reliable, keep last 10.
        q = Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
                Policy.History.KeepLast(10), Policy.Durability.Volatile)
        ty = {"std_msgs/msg/Float64MultiArray": Float64MultiArray,
              "sensor_msgs/msg/JointState": JointState,
              "control_msgs/msg/JointCommand": JointCommand}[a.command_type]
        t = Topic(dp, "rt" + a.command_topic, ty, qos=q)
        keep["r"] = DataReader(dp, t, qos=q, listener=OnData())

    started = time.time()
    ended = publish(a, on_ready=subscribe)
    # The host's last commands (its zero at the end) after the state ends.
    time.sleep(a.linger)
    with lock:
        out = {"started": started, "state_ended": ended, "commands": got}
    with open(a.out, "w") as f:
        json.dump(out, f)


def script(a):
    """The lab's messages of a recording as lines for the Fast DDS peer
    (tests/fastdds/peer.cpp), in time order."""
    frame = lambda h: h.frame_id or "-"
    nums = lambda v: " ".join([str(len(v))] + [repr(float(x)) for x in v])
    with open(a.out, "w") as f:
        for ns, topic, schema, m in read(a.recording, a.skip_phase):
            if topic in a.skip:
                continue
            if isinstance(m, JointState):
                h = m.header
                names = " ".join([str(len(m.name))] + list(m.name))
                line = (f"J {h.stamp.sec} {h.stamp.nanosec} {frame(h)} {names} "
                        f"{nums(m.position)} {nums(m.velocity)} {nums(m.effort)}")
            elif isinstance(m, Float64MultiArray):
                line = f"M {nums(m.data)}"
            else:
                h, fo, to = m.header, m.wrench.force, m.wrench.torque
                line = (f"W {h.stamp.sec} {h.stamp.nanosec} {frame(h)} "
                        + " ".join(repr(x) for x in (fo.x, fo.y, fo.z, to.x, to.y, to.z)))
            f.write(f"{ns} {topic} {line}\n")


def nodes(a):
    """The ROS 2 nodes on the domain, as `ros2 node list` learns them."""
    import json
    from cyclonedds.builtin import (BuiltinDataReader, BuiltinTopicDcpsPublication,
                                    BuiltinTopicDcpsSubscription)
    from cyclonedds.idl.types import array, uint8
    from cyclonedds.sub import DataReader

    @dataclass
    @annotate.final
    class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
        data: array[uint8, 16] = field(default_factory=lambda: [0] * 16)

    @dataclass
    @annotate.final
    class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
        node_namespace: str = ""
        node_name: str = ""
        reader_gid_seq: sequence[Gid] = field(default_factory=list)
        writer_gid_seq: sequence[Gid] = field(default_factory=list)

    @dataclass
    @annotate.final
    class ParticipantEntitiesInfo(IdlStruct,
                                  typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
        gid: Gid = field(default_factory=Gid)
        node_entities_info_seq: sequence[NodeEntitiesInfo] = field(default_factory=list)

    dp = DomainParticipant(a.domain)
    q = Qos(Policy.Reliability.Reliable(max_blocking_time=duration(milliseconds=100)),
            Policy.History.KeepLast(1), Policy.Durability.TransientLocal)
    r = DataReader(dp, Topic(dp, "ros_discovery_info", ParticipantEntitiesInfo, qos=q), qos=q)
    hexs = lambda g: bytes(g.data).hex()
    found = {}
    deadline = time.monotonic() + a.timeout
    while time.monotonic() < deadline:
        for m in r.read(N=100):
            if hasattr(m, "gid"):
                for n in m.node_entities_info_seq:
                    name = (n.node_namespace.rstrip("/") + "/" + n.node_name)
                    found[name] = {"gid": hexs(m.gid),
                                   "readers": [hexs(g) for g in n.reader_gid_seq],
                                   "writers": [hexs(g) for g in n.writer_gid_seq]}
        if a.wait_for in found:
            break
        time.sleep(0.1)
    time.sleep(0.5)
    endpoints = {}
    for kind, topic in (("reader", BuiltinTopicDcpsSubscription),
                        ("writer", BuiltinTopicDcpsPublication)):
        for e in BuiltinDataReader(dp, topic).read(N=10000):
            ud = e.qos[Policy.Userdata] if Policy.Userdata in e.qos else None
            endpoints[e.key.bytes.hex()] = {
                "kind": kind, "topic": e.topic_name, "type": e.type_name,
                "participant": e.participant_key.bytes.hex(),
                "user_data": ud.data.decode("latin-1") if ud else ""}
    with open(a.out, "w") as f:
        json.dump({"nodes": found, "endpoints": endpoints}, f)


def main():
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="cmd", required=True)
    nd = sub.add_parser("nodes")
    nd.add_argument("--domain", type=int, default=0)
    nd.add_argument("--out", required=True)
    nd.add_argument("--wait-for", required=True)
    nd.add_argument("--timeout", type=float, default=20.0)
    sc = sub.add_parser("script")
    sc.add_argument("recording")
    sc.add_argument("--out", required=True)
    sc.add_argument("--skip-phase", action="store_true")
    sc.add_argument("--skip", default="")
    pb = sub.add_parser("publish")
    dr = sub.add_parser("drive")
    dr.add_argument("--command-topic", required=True)
    dr.add_argument("--out", required=True)
    dr.add_argument("--linger", type=float, default=2.0)
    dr.add_argument("--command-type", default="std_msgs/msg/Float64MultiArray")
    for pb in (pb, dr):
        options(pb)
    a = p.parse_args()
    if a.cmd == "nodes":
        return nodes(a)
    a.skip = set(a.skip.split(",")) if a.skip else set()
    if a.cmd == "script":
        return script(a)
    a.typehash = dict(t.split("=", 1) for t in a.typehash)
    if a.cmd == "publish":
        publish(a)
    else:
        drive(a)


def options(pb):
    pb.add_argument("recording")
    pb.add_argument("--domain", type=int, default=0)
    pb.add_argument("--speed", type=float, default=1.0)
    pb.add_argument("--match-timeout", type=float, default=20.0)
    pb.add_argument("--settle", type=float, default=0.5)
    pb.add_argument("--skip-phase", action="store_true")
    pb.add_argument("--nan-every", type=int, default=0)
    pb.add_argument("--wrong-type", default=None)
    pb.add_argument("--bad-layout", default=None)
    pb.add_argument("--vanish-after", type=float, default=None)
    pb.add_argument("--flood-x", type=int, default=0)
    pb.add_argument("--stop-after", type=float, default=None)
    pb.add_argument("--bad-stamps-every", type=int, default=0)
    pb.add_argument("--skip", default="", help="topics not to publish, comma-separated")
    pb.add_argument("--typehash", action="append", default=[],
                    help="TOPIC=RIHS01_...: the USER_DATA `typehash=` of that topic's writer")


if __name__ == "__main__":
    main()
