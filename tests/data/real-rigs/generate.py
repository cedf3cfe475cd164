#!/usr/bin/env python3
"""Writes the real-rig test logs in this folder with peer writers, not graspcaps' own.

ROS 2 logs come from PyPI's `mcap-ros2-support` writer, the ROS 1 log from `mcap-ros1-support`
(the same encoding `mcap convert` gives a converted .bag), compressed depth from `pypng` (16-bit
greyscale PNG) and from an RVL encoder written here from Wilson's paper; the rosbag2 folder is
two split files and the metadata.yaml that `ros2 bag record` writes. Each log is a realsense-ros
4.x + Franka Hand rig (topics/realsense-franka.toml) doing two grasp attempts without graspcaps
events, so attempts come from the finger joints: one closes on an object (35 mm), one closes
empty. Depth runs at 1 Hz; every frame's source values are written beside the logs
(`NAME.depth.u16` in millimetres, or `.f32` in metres, little endian, frames in time order) so
tests can check the decoded depth.

    python3 -m venv /tmp/peer && /tmp/peer/bin/pip install -r requirements.txt
    /tmp/peer/bin/python generate.py
"""

import io
import json
import os
import shutil
import struct

import png
import yaml
from mcap.writer import CompressionType
from mcap_ros1._vendor.genpy.dynamic import generate_dynamic
from mcap_ros1.writer import Writer as Ros1Writer
from mcap_ros2.writer import Writer as Ros2Writer

HERE = os.path.dirname(os.path.abspath(__file__))
T0 = 1_765_000_000 * 10**9
W, H = 64, 48
DEPTH = "/camera/camera/aligned_depth_to_color/image_raw"
INFO = "/camera/camera/aligned_depth_to_color/camera_info"
CAMERA_FRAME = "camera_color_optical_frame"
BASE, TOOL = "fr3_link0", "fr3_hand_tcp"
FINGERS = ["fr3_finger_joint1", "fr3_finger_joint2"]
ARM = [f"fr3_joint{i}" for i in range(1, 8)]
SECONDS = 8.0

SEP = "=" * 80 + "\n"
R2_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
R2_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
R2 = {
    "sensor_msgs/msg/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n"
    + SEP + R2_HEADER + SEP + R2_TIME,
    "sensor_msgs/msg/Image": "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
    "uint8 is_bigendian\nuint32 step\nuint8[] data\n" + SEP + R2_HEADER + SEP + R2_TIME,
    "sensor_msgs/msg/CameraInfo": "std_msgs/Header header\nuint32 height\nuint32 width\n"
    "string distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\n"
    "uint32 binning_x\nuint32 binning_y\nsensor_msgs/RegionOfInterest roi\n"
    + SEP + R2_HEADER + SEP + R2_TIME + SEP
    + "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\n"
    "uint32 width\nbool do_rectify\n",
    "sensor_msgs/msg/JointState": "std_msgs/Header header\nstring[] name\nfloat64[] position\n"
    "float64[] velocity\nfloat64[] effort\n" + SEP + R2_HEADER + SEP + R2_TIME,
    "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms\n" + SEP
    + "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\n"
    "geometry_msgs/Transform transform\n" + SEP + R2_HEADER + SEP + R2_TIME + SEP
    + "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\n"
    "geometry_msgs/Quaternion rotation\n" + SEP + "MSG: geometry_msgs/Vector3\nfloat64 x\n"
    "float64 y\nfloat64 z\n" + SEP + "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\n"
    "float64 z\nfloat64 w\n",
}

R1_HEADER = "MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n"
R1 = {
    "sensor_msgs/Image": "Header header\nuint32 height\nuint32 width\nstring encoding\n"
    "uint8 is_bigendian\nuint32 step\nuint8[] data\n" + SEP + R1_HEADER,
    "sensor_msgs/CameraInfo": "Header header\nuint32 height\nuint32 width\n"
    "string distortion_model\nfloat64[] D\nfloat64[9] K\nfloat64[9] R\nfloat64[12] P\n"
    "uint32 binning_x\nuint32 binning_y\nRegionOfInterest roi\n" + SEP + R1_HEADER + SEP
    + "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\n"
    "uint32 width\nbool do_rectify\n",
    "sensor_msgs/JointState": "Header header\nstring[] name\nfloat64[] position\n"
    "float64[] velocity\nfloat64[] effort\n" + SEP + R1_HEADER,
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms\n" + SEP
    + "MSG: geometry_msgs/TransformStamped\nHeader header\nstring child_frame_id\n"
    "Transform transform\n" + SEP + R1_HEADER + SEP
    + "MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n" + SEP
    + "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n" + SEP
    + "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
}


def opening(t):
    """Gripper opening (m) at t seconds: attempt 1 closes on a 35 mm object at 1.5-2.0 s and
    re-opens at 3.5 s; attempt 2 closes empty at 5.0-5.5 s and re-opens at 7.0 s."""
    def close(t, start, end, to):
        if t < start:
            return 0.08
        if t < end:
            return 0.08 + (to - 0.08) * (t - start) / (end - start)
        return to
    if t < 3.5:
        return close(t, 1.5, 2.0, 0.035)
    if t < 5.0:
        return 0.08
    if t < 7.0:
        return close(t, 5.0, 5.5, 0.0)
    return 0.08


def depth_mm(k):
    """Frame k of the depth source (mm): a table at 600 mm, a box rising to 520 mm that moves a
    pixel per frame, a gradient, and holes (0 = no reading)."""
    rows = []
    for y in range(H):
        row = []
        for x in range(W):
            v = 600 + (x * 3 + y * 5 + k) % 7
            if 20 + k % 5 <= x < 40 + k % 5 and 14 <= y < 34:
                v = 520 + (x + y) % 4
            if (x * 7 + y * 13 + k) % 29 == 0:
                v = 0
            row.append(v)
        rows.append(row)
    return rows


def png16(rows):
    buf = io.BytesIO()
    png.Writer(W, H, greyscale=True, bitdepth=16).write(buf, rows)
    return buf.getvalue()


def rvl(values):
    """RVL (Wilson 2017): zero/non-zero runs, zigzag deltas, 3-bit nibbles with a continuation
    bit, low bits first, eight per little-endian u32 with the first in the top bits."""
    out, word, used = bytearray(), 0, 0

    def vle(v):
        nonlocal word, used
        while True:
            n = v & 7
            v >>= 3
            if v:
                n |= 8
            word = ((word << 4) | n) & 0xFFFFFFFF
            used += 1
            if used == 8:
                out.extend(struct.pack("<I", word))
                word, used = 0, 0
            if not v:
                break

    prev, i = 0, 0
    while i < len(values):
        z = 0
        while i + z < len(values) and values[i + z] == 0:
            z += 1
        i += z
        nz = 0
        while i + nz < len(values) and values[i + nz] != 0:
            nz += 1
        vle(z)
        vle(nz)
        for v in values[i : i + nz]:
            d = v - prev
            vle(((d << 1) ^ (d >> 31)) & 0xFFFFFFFF)
            prev = v
        i += nz
    if used:
        out.extend(struct.pack("<I", (word << (4 * (8 - used))) & 0xFFFFFFFF))
    return bytes(out)


def config_header(a=0.0, b=0.0):
    return struct.pack("<iff", 0, a, b)


def compressed(kind, k):
    """(format, data, source bytes, source suffix) of frame k."""
    mm = depth_mm(k)
    flat = [v for r in mm for v in r]
    src16 = struct.pack(f"<{len(flat)}H", *flat)
    if kind == "png":  # Humble/Iron: a bare compressedDepth is PNG
        return "16UC1; compressedDepth", config_header() + png16(mm), src16, "u16"
    if kind == "rvl":
        payload = struct.pack("<II", W, H) + rvl(flat)
        return "16UC1; compressedDepth rvl", config_header() + payload, src16, "u16"
    if kind == "plain":
        return "16UC1; png compressed ", png16(mm), src16, "u16"
    if kind == "32f":
        z0, dmax = 100.0, 10.0
        a = z0 * (z0 + 1.0)
        b = 1.0 - a / dmax
        metres = [v / 1000.0 for v in flat]
        # Quantised as image_transport does (float32 arithmetic, truncated; 0 = no reading).
        a32, b32 = struct.unpack("<ff", struct.pack("<ff", a, b))
        q = [int(a32 / m + b32) if m > 0 else 0 for m in metres]
        rows = [q[y * W : (y + 1) * W] for y in range(H)]
        src = struct.pack(f"<{len(metres)}f", *[m if m > 0 else float("nan") for m in metres])
        return "32FC1; compressedDepth png", config_header(a32, b32) + png16(rows), src, "f32"
    raise ValueError(kind)


def stamp(t_ns):
    return {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9}


def camera_info(t_ns):
    return {
        "header": {"stamp": stamp(t_ns), "frame_id": CAMERA_FRAME},
        "height": H, "width": W, "distortion_model": "plumb_bob", "d": [0.0] * 5,
        "k": [60.0, 0, 32.0, 0, 60.0, 24.0, 0, 0, 1], "r": [1, 0, 0, 0, 1, 0, 0, 0, 1],
        "p": [60.0, 0, 32.0, 0, 0, 60.0, 24.0, 0, 0, 0, 1, 0], "binning_x": 0, "binning_y": 0,
        "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False},
    }


def transform(t_ns, parent, child, xyz, q):
    return {
        "header": {"stamp": stamp(t_ns), "frame_id": parent},
        "child_frame_id": child,
        "transform": {"translation": dict(zip("xyz", xyz)), "rotation": dict(zip("xyzw", q))},
    }


def timeline():
    """(t_ns, kind, k) of every message, in time order."""
    events = [(T0, "tf_static", 0)]
    for i in range(int(SECONDS * 50)):
        events.append((T0 + i * 20_000_000, "joints", i))
    for i in range(int(SECONDS * 10)):
        events.append((T0 + i * 100_000_000 + 5_000_000, "tf", i))
    for i in range(int(SECONDS)):
        t = T0 + i * 1_000_000_000 + 7_000_000
        events.append((t, "info", i))
        events.append((t + 1_000_000, "depth", i))
    return sorted(events)


def joints(t_ns):
    w = opening((t_ns - T0) / 1e9)
    return FINGERS + ARM, [w / 2, w / 2] + [0.1 * j for j in range(7)]


def ros2_messages(kind, frames):
    """(topic, schema, message, t_ns) of a ROS 2 log whose depth is `kind`."""
    for t, what, k in timeline():
        h = {"stamp": stamp(t), "frame_id": ""}
        if what == "tf_static":
            msg = {"transforms": [transform(t, BASE, CAMERA_FRAME, (0.5, 0.0, 0.6), (1, 0, 0, 0))]}
            yield "/tf_static", "tf2_msgs/msg/TFMessage", msg, t
        elif what == "tf":
            msg = {"transforms": [transform(t, BASE, TOOL, (0.5, 0.0, 0.3 + 0.01 * (k % 10)), (1, 0, 0, 0))]}
            yield "/tf", "tf2_msgs/msg/TFMessage", msg, t
        elif what == "joints":
            names, pos = joints(t)
            msg = {"header": h, "name": names, "position": pos, "velocity": [], "effort": []}
            yield "/joint_states", "sensor_msgs/msg/JointState", msg, t
        elif what == "info":
            yield INFO, "sensor_msgs/msg/CameraInfo", camera_info(t), t
        else:
            fmt, data, src, suffix = compressed(kind, k)
            frames.append((src, suffix))
            msg = {"header": {"stamp": stamp(t), "frame_id": CAMERA_FRAME}, "format": fmt, "data": data}
            yield DEPTH + "/compressedDepth" if "compressedDepth" in fmt else DEPTH + "/compressed", \
                "sensor_msgs/msg/CompressedImage", msg, t


def write_ros2(path, messages, split_at_ns=None):
    """Writes `messages`; with `split_at_ns`, into NAME_0.mcap and NAME_1.mcap as rosbag2 splits,
    /tf_static only in the first (it is not repeated), and returns per-file message counts."""
    files, writer, schemas, counts = [], None, {}, []

    def open_next():
        nonlocal writer, schemas
        if writer:
            writer.finish()
        f = open(path.format(len(files)), "wb")
        files.append(f)
        # rosbag2's MCAP writer: chunked, uncompressed by default; Foxglove's writers: zstd.
        writer = Ros2Writer(
            f, compression=CompressionType.NONE if split_at_ns else CompressionType.ZSTD
        )
        schemas = {}
        counts.append(0)

    open_next()
    for topic, schema, msg, t in messages:
        if split_at_ns is not None and len(files) == 1 and t >= split_at_ns:
            open_next()
        if schema not in schemas:
            schemas[schema] = writer.register_msgdef(schema, R2[schema])
        writer.write_message(topic, schemas[schema], msg, log_time=t, publish_time=t)
        counts[-1] += 1
    writer.finish()
    for f in files:
        f.close()
    return counts


def write_frames(name, frames):
    """Every frame's source, concatenated in time order (frame k was recorded at k s + 8 ms)."""
    with open(os.path.join(HERE, f"{name}.depth.{frames[0][1]}"), "wb") as f:
        for src, _ in frames:
            f.write(src)


def ros1_log(path, frames):
    classes = {name: generate_dynamic(name, text)[name] for name, text in R1.items()}
    Header = generate_dynamic("sensor_msgs/Image", R1["sensor_msgs/Image"])["std_msgs/Header"]
    gen = {n: generate_dynamic(n, R1[n]) for n in R1}
    with open(path, "wb") as f:
        w = Ros1Writer(f)
        for t, what, k in timeline():
            def header(frame_id, cls_name):
                hdr = gen[cls_name]["std_msgs/Header"]()
                hdr.seq = k
                hdr.stamp.secs, hdr.stamp.nsecs = t // 10**9, t % 10**9
                hdr.frame_id = frame_id
                return hdr

            def tfm(parent, child, xyz):
                m = gen["tf2_msgs/TFMessage"]
                ts = m["geometry_msgs/TransformStamped"]()
                ts.header = header(parent, "tf2_msgs/TFMessage")
                ts.child_frame_id = child
                ts.transform.translation.x, ts.transform.translation.y, ts.transform.translation.z = xyz
                q = ts.transform.rotation
                q.x, q.y, q.z, q.w = 1.0, 0.0, 0.0, 0.0
                msg = classes["tf2_msgs/TFMessage"]()
                msg.transforms = [ts]
                return msg

            if what == "tf_static":
                w.write_message("/tf_static", tfm(BASE, CAMERA_FRAME, (0.5, 0.0, 0.6)), t, t)
            elif what == "tf":
                w.write_message("/tf", tfm(BASE, TOOL, (0.5, 0.0, 0.3 + 0.01 * (k % 10))), t, t)
            elif what == "joints":
                msg = classes["sensor_msgs/JointState"]()
                msg.header = header("", "sensor_msgs/JointState")
                msg.name, msg.position = joints(t)
                w.write_message("/joint_states", msg, t, t)
            elif what == "info":
                ci = camera_info(t)
                msg = classes["sensor_msgs/CameraInfo"]()
                msg.header = header(CAMERA_FRAME, "sensor_msgs/CameraInfo")
                msg.height, msg.width, msg.distortion_model = H, W, "plumb_bob"
                msg.D, msg.K, msg.R, msg.P = ci["d"], ci["k"], ci["r"], ci["p"]
                w.write_message(INFO, msg, t, t)
            else:
                flat = [v for r in depth_mm(k) for v in r]
                src = struct.pack(f"<{len(flat)}H", *flat)
                frames.append((src, "u16"))
                msg = classes["sensor_msgs/Image"]()
                msg.header = header(CAMERA_FRAME, "sensor_msgs/Image")
                msg.height, msg.width, msg.encoding = H, W, "16UC1"
                msg.is_bigendian, msg.step, msg.data = 0, W * 2, src
                w.write_message(DEPTH, msg, t, t)
        w.finish()


def bag_metadata(folder, name, counts, messages):
    topics = {}
    for topic, schema, _, _ in messages:
        topics.setdefault(topic, [schema, 0])[1] += 1
    files = [f"{name}_{i}.mcap" for i in range(len(counts))]
    info = {
        "version": 8,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(SECONDS * 1e9)},
        "starting_time": {"nanoseconds_since_epoch": T0},
        "message_count": sum(counts),
        "topics_with_message_count": [
            {"topic_metadata": {"name": t, "type": s, "serialization_format": "cdr",
                                "offered_qos_profiles": "", "type_description_hash": ""},
             "message_count": n}
            for t, (s, n) in topics.items()
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": files,
        "files": [{"path": f, "starting_time": {"nanoseconds_since_epoch": T0},
                   "duration": {"nanoseconds": 0}, "message_count": c}
                  for f, c in zip(files, counts)],
        "custom_data": {},
        "ros_distro": "jazzy",
    }
    with open(os.path.join(folder, "metadata.yaml"), "w") as f:
        yaml.safe_dump({"rosbag2_bagfile_information": info}, f, sort_keys=False)


def main():
    for p in os.listdir(HERE):
        if p.endswith((".mcap", ".u16", ".f32")):
            os.remove(os.path.join(HERE, p))
    for kind in ["png", "rvl", "plain", "32f"]:
        name = f"ros2-compressed-{kind}"
        frames = []
        msgs = list(ros2_messages(kind, frames))
        write_ros2(os.path.join(HERE, name + ".mcap"), msgs)
        write_frames(name, frames)
    frames = []
    ros1_log(os.path.join(HERE, "ros1-raw.mcap"), frames)
    write_frames("ros1-raw", frames)
    # A rosbag2 folder split in the middle of attempt 1 (between its close and its re-open).
    name = "rosbag2_2026_12_14-10_00_00"
    folder = os.path.join(HERE, name)
    shutil.rmtree(folder, ignore_errors=True)
    os.makedirs(folder)
    frames = []
    msgs = list(ros2_messages("png", frames))
    counts = write_ros2(os.path.join(folder, name + "_{}.mcap"), msgs, split_at_ns=T0 + 2_600_000_000)
    bag_metadata(folder, name, counts, msgs)
    write_frames(name, frames)
    summary = {"seconds": SECONDS, "width": W, "height": H, "t0_ns": T0,
               "split_at_ns": T0 + 2_600_000_000, "bag_file_messages": counts}
    with open(os.path.join(HERE, "expected.json"), "w") as f:
        json.dump(summary, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
