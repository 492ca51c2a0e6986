"""Interoperability of hrc's logs with the Python ROS 2 tools, run by the hrc-tests suite.

    python interop.py read BAG         decode BAG with rosbags (AnyReader) and with mcap +
                                       mcap-ros2-support; print one JSON object per message
    python interop.py write OUTDIR     write bags the way other tools do, in every variant, and
                                       OUTDIR/manifest.json with what each holds

The msg definitions of hrc_msgs are read from datasets/msg (the rosbags type store learns
them from their .msg text, as a user's would).
"""

import json
import shutil
import sys
from pathlib import Path


SPEC = Path(__file__).resolve().parents[2] / "datasets" / "msg"


def typestore():
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    ts = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for name in ("VoxelGrid", "SafetyState", "TaskEvent"):
        types.update(get_types_from_msg((SPEC / f"{name}.msg").read_text(), f"hrc_msgs/msg/{name}"))
    ts.register(types)
    return ts


def plain(value):
    """A decoded message as JSON-able data."""
    if hasattr(value, "__dataclass_fields__"):
        return {k: plain(getattr(value, k)) for k in value.__dataclass_fields__ if k != "__msgtype__"}
    if hasattr(value, "tolist"):
        v = value.tolist()
        return bytes(v).hex() if str(getattr(value, "dtype", "")) == "uint8" else v
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if hasattr(value, "__slots__") and not isinstance(value, (int, float, str, bool)):
        return {k: plain(getattr(value, k)) for k in value.__slots__}
    if isinstance(value, (bytes, bytearray)):
        return bytes(value).hex()
    return value


def read(bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    out = []
    with AnyReader([Path(bag)], default_typestore=typestore()) as reader:
        for conn, t, raw in reader.messages():
            out.append({"reader": "rosbags", "topic": conn.topic, "type": conn.msgtype, "log_time": t, "msg": plain(reader.deserialize(raw, conn.msgtype))})
    with open(bag, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        profile = reader.get_header().profile
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            out.append({"reader": "mcap", "profile": profile, "topic": channel.topic, "type": schema.name, "log_time": message.log_time, "msg": plain(decoded)})
    for o in out:
        print(json.dumps(o))


def joint_state_cdr(ts, t_ns, k):
    from rosbags.typesys.stores.ros2_humble import builtin_interfaces__msg__Time as Time
    from rosbags.typesys.stores.ros2_humble import sensor_msgs__msg__JointState as JointState
    from rosbags.typesys.stores.ros2_humble import std_msgs__msg__Header as Header
    import numpy as np

    msg = JointState(
        header=Header(stamp=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id="base"),
        name=["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"],
        position=np.array([0.001 * k, -1.3, 1.2, -1.4, -1.57, 0.0], dtype=np.float64),
        velocity=np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.002 * k], dtype=np.float64),
        effort=np.array([], dtype=np.float64),
    )
    return ts.serialize_cdr(msg, "sensor_msgs/msg/JointState")


def voxel_cdr(ts, t_ns, k):
    from rosbags.typesys.stores.ros2_humble import builtin_interfaces__msg__Time as Time
    from rosbags.typesys.stores.ros2_humble import geometry_msgs__msg__Point as Point
    from rosbags.typesys.stores.ros2_humble import std_msgs__msg__Header as Header
    import numpy as np

    cls = ts.types["hrc_msgs/msg/VoxelGrid"]
    cells = np.zeros(4 * 3 * 2, dtype=np.uint8)
    cells[k % 24] = 5
    msg = cls(header=Header(stamp=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9), frame_id="cell"), origin=Point(x=0.0, y=0.0, z=0.0), resolution=0.1, size_x=4, size_y=3, size_z=2, cells=cells)
    return ts.serialize_cdr(msg, "hrc_msgs/msg/VoxelGrid")


def messages(ts, n):
    """(topic, type, log_time_ns, cdr bytes) of a small session, in time order."""
    out = []
    for k in range(n):
        t = 1_000_000_000 + k * 2_000_000
        out.append(("/joint_states", "sensor_msgs/msg/JointState", t, bytes(joint_state_cdr(ts, t, k))))
        if k % 7 == 0:
            out.append(("/rs4/voxels", "hrc_msgs/msg/VoxelGrid", t + 1, bytes(voxel_cdr(ts, t + 1, k))))
    return out


def msgdef(ts, name):
    text, _ = ts.generate_msgdef(name, ros_version=2)
    return text


def write(outdir):
    from mcap.writer import CompressionType, IndexType, Writer
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Rosbag2Writer

    ts = typestore()
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    msgs = messages(ts, 300)
    manifest = {"messages": [{"topic": t, "log_time": lt, "data": d.hex()} for t, _, lt, d in msgs], "bags": []}
    variants = []
    for compression in (CompressionType.ZSTD, CompressionType.LZ4, CompressionType.NONE):
        for chunked in (True, False):
            for indexes in (IndexType.ALL, IndexType.NONE):
                for summary in (True, False):
                    for chunk_size in (512, 1 << 20):
                        if not chunked and (compression != CompressionType.NONE or chunk_size != 512):
                            continue
                        variants.append((compression, chunked, indexes, summary, chunk_size))
    for compression, chunked, indexes, summary, chunk_size in variants:
        name = f"py_{compression.name.lower()}_{'chunked' if chunked else 'flat'}_{indexes.name.lower()}_{'summary' if summary else 'nosummary'}_{chunk_size}.mcap"
        with open(outdir / name, "wb") as f:
            w = Writer(f, chunk_size=chunk_size, compression=compression, index_types=indexes, use_chunking=chunked, use_statistics=summary, use_summary_offsets=summary, repeat_channels=summary, repeat_schemas=summary)
            w.start(profile="ros2", library="interop.py")
            channels = {}
            for topic, ty, lt, data in msgs:
                if topic not in channels:
                    sid = w.register_schema(name=ty, encoding="ros2msg", data=msgdef(ts, ty).encode())
                    channels[topic] = w.register_channel(topic=topic, message_encoding="cdr", schema_id=sid)
                w.add_message(channel_id=channels[topic], log_time=lt, data=data, publish_time=lt)
            w.finish()
        manifest["bags"].append(name)
    # A rosbag2 directory split into two files, as ROS 2 writes one with max_bagfile_size.
    split = outdir / "rosbags_split"
    parts = []
    half = len(msgs) // 2
    for i, chunk in enumerate((msgs[:half], msgs[half:])):
        part = outdir / f"part{i}"
        if part.exists():
            shutil.rmtree(part)
        with Rosbag2Writer(part, version=9, storage_plugin=StoragePlugin.MCAP) as w:
            conns = {}
            for topic, ty, lt, data in chunk:
                if topic not in conns:
                    conns[topic] = w.add_connection(topic, ty, typestore=ts)
                w.write(conns[topic], lt, data)
        parts.append(part)
    if split.exists():
        shutil.rmtree(split)
    split.mkdir()
    files = []
    for i, part in enumerate(parts):
        (mcap_file,) = part.glob("*.mcap")
        target = f"rosbags_split_{i}.mcap"
        shutil.move(str(mcap_file), split / target)
        files.append(target)
    meta = (parts[0] / "metadata.yaml").read_text()
    lines = []
    skip = False
    for line in meta.splitlines():
        if line.strip().startswith("relative_file_paths:"):
            lines.append(line)
            indent = line[: len(line) - len(line.lstrip())] + "  "
            lines.extend(f"{indent}- {f}" for f in files)
            skip = True
            continue
        if skip and line.strip().startswith("- "):
            continue
        skip = False
        lines.append(line)
    (split / "metadata.yaml").write_text("\n".join(lines) + "\n")
    for part in parts:
        shutil.rmtree(part)
    manifest["bags"].append("rosbags_split")
    (outdir / "manifest.json").write_text(json.dumps(manifest))


if __name__ == "__main__":
    {"read": read, "write": write}[sys.argv[1]](sys.argv[2])
