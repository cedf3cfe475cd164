#!/usr/bin/env python3
"""Writes the real-frame benchmark's trial logs and masks from `sources/` and `labels.json`, with
peer writers (PyPI's `mcap-ros2-support`), not graspcaps' own.

Per frame, one log `NAME.mcap` in the trial-log contract (docs/trial-log.md) and its mask
`NAME.mask.png`:

- the rig's calibration from the table: a plane fitted to the frame's points (RANSAC over 1 cm,
  then least squares over the inliers) gives the base frame a rig would have: z up along the
  table's normal (towards the camera), the origin on the table below the camera, x along the
  optical axis as the table sees it; recorded as the static transform `base_link` ->
  `camera_depth_optical_frame` on `/tf_static`, as a calibrated rig records its camera;
- one grasp attempt per object, in `labels.json`'s order: `attempt_start` (the scenario, and
  every object on the table with the person's class), the camera info, the frame itself
  (`compressedDepth` PNG, as realsense-ros records it), a `grasp` event at the object's mask
  centroid (top-down, fully open: it marks the target as a robot's executed grasp would), and
  `attempt_end` naming the object (no outcome: nothing was grasped);
- the mask: 8-bit, the depth frame's size, pixel value k where attempt k's object is (0 nowhere).
  How a mask is drawn is in `labels.json`'s `about`.

    python3 -m venv /tmp/peer && /tmp/peer/bin/pip install -r requirements.txt
    /tmp/peer/bin/python generate.py
"""

import importlib.util
import io
import json
import os
import struct

import numpy as np
import png
from PIL import Image, ImageDraw

# The peer schemas and stamps the real-rig logs are written with (tests/data/real-rigs).
_spec = importlib.util.spec_from_file_location(
    "real_rigs", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "real-rigs", "generate.py"))
_rigs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_rigs)
R2, stamp = _rigs.R2, _rigs.stamp

SCHEMAS = {**R2, "std_msgs/msg/String": "string data\n"}

from mcap.writer import CompressionType  # noqa: E402
from mcap_ros2.writer import Writer  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
T0 = 1_766_000_000 * 10**9
ATTEMPT_NS = 2 * 10**9
OPTICAL = "camera_depth_optical_frame"
BASE = "base_link"
DEPTH = "/camera/depth/image_raw/compressedDepth"
INFO = "/camera/depth/camera_info"
EVENTS = "/graspcaps/events"
# A mask pixel stands at least this far above the table around its polygon (metres).
MASK_HEIGHT = 0.006
# Width of the ring around a polygon the local table is fitted to (pixels).
RING = 24


def read_depth(path):
    w, h, rows, _ = png.Reader(filename=path).read()
    return np.array([np.array(r, dtype=np.uint16) for r in rows]).reshape(h, w)


def points(mm, k):
    """Camera-frame points (metres, h x w x 3) of a depth frame of millimetres, NaN without a reading."""
    h, w = mm.shape
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    z = np.where(mm > 0, mm / 1000.0, np.nan)
    return np.stack([(u - k["cx"]) / k["fx"] * z, (v - k["cy"]) / k["fy"] * z, z], axis=-1)


def fit_plane(p, seed=0, iterations=500, band=0.01):
    """(normal, d) with n . p = d, n towards the camera (the origin), of the points `p` (n x 3)."""
    rng = np.random.default_rng(seed)
    best, best_n = None, -1
    for _ in range(iterations):
        a, b, c = p[rng.choice(len(p), 3, replace=False)]
        n = np.cross(b - a, c - a)
        if np.linalg.norm(n) < 1e-12:
            continue
        n /= np.linalg.norm(n)
        inliers = np.abs(p @ n - n @ a) < band
        if inliers.sum() > best_n:
            best, best_n = inliers, inliers.sum()
    q = p[best]
    centre = q.mean(axis=0)
    n = np.linalg.svd(q - centre, full_matrices=False)[2][2]
    d = n @ centre
    if d > 0:  # the camera (the origin) on the side the normal points to
        n, d = -n, -d
    return n, d


def calibration(p, n, d):
    """The camera's pose in the base frame (4 x 4) from the table plane n . p = d (camera frame)."""
    z = n
    foot = n * d  # the camera's foot on the table (d < 0: -d is the camera's height)
    x = np.array([0.0, 0.0, 1.0]) - (np.array([0.0, 0.0, 1.0]) @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    base_in_camera = np.eye(4)
    base_in_camera[:3, 0], base_in_camera[:3, 1], base_in_camera[:3, 2] = x, y, z
    base_in_camera[:3, 3] = foot
    return np.linalg.inv(base_in_camera)


def quaternion(r):
    """[x, y, z, w] of a rotation matrix."""
    t = np.trace(r)
    if t > 0:
        s = np.sqrt(t + 1.0) * 2
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k]) * 2
        q = [0.0, 0.0, 0.0, (r[k, j] - r[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
    q = np.array(q)
    return (q if q[3] >= 0 else -q).tolist()


def polygon_mask(shape, polygon, grow=0):
    img = Image.new("L", (shape[1], shape[0]), 0)
    draw = ImageDraw.Draw(img)
    draw.polygon([tuple(p) for p in polygon], fill=1)
    m = np.array(img, dtype=bool)
    if grow:
        from scipy import ndimage

        m = ndimage.binary_dilation(m, iterations=grow)
    return m


def masks(frame, labels, mm, p):
    """The label image (attempt k's object = k) of a frame."""
    h, w = mm.shape
    valid = mm > 0
    source = None
    if os.path.exists(os.path.join(frame, "cleargrasp-mask.png")):
        source = np.array(Image.open(os.path.join(frame, "cleargrasp-mask.png"))) > 0
    polys = [polygon_mask(mm.shape, o["polygon"]) for o in labels["objects"]]
    anywhere = np.any(polys, axis=0)
    out = np.zeros((h, w), dtype=np.uint8)
    for k, (o, inside) in enumerate(zip(labels["objects"], polys), start=1):
        free = inside & valid & (out == 0)
        if o.get("source_mask"):
            pick = free & source
        else:
            ring = polygon_mask(mm.shape, o["polygon"], grow=RING) & ~anywhere & valid
            n, d = fit_plane(p[ring], seed=k, iterations=200, band=0.005)
            height = p @ n - d  # above the table, towards the camera
            pick = free & (height >= MASK_HEIGHT)
        out[pick] = k
    return out


def compressed_depth(mm):
    """`16UC1; compressedDepth png`: the 12-byte ConfigHeader, then a 16-bit PNG of millimetres."""
    h, w = mm.shape
    buf = io.BytesIO()
    png.Writer(w, h, greyscale=True, bitdepth=16, compression=6).write(buf, mm.tolist())
    return struct.pack("<iff", 0, 0.0, 0.0) + buf.getvalue()


def write_log(path, name, labels, mm, k, pose, mask, p):
    h, w = mm.shape
    schemas = {}
    with open(path, "wb") as f:
        out = Writer(f, chunk_size=1 << 20, compression=CompressionType.ZSTD)

        def message(topic, schema, t, msg):
            if schema not in schemas:
                schemas[schema] = out.register_msgdef(schema, SCHEMAS[schema])
            out.write_message(topic, schemas[schema], msg, log_time=t, publish_time=t)

        r, t = pose[:3, :3], pose[:3, 3]
        message("/tf_static", "tf2_msgs/msg/TFMessage", T0, {"transforms": [{
            "header": {"stamp": stamp(T0), "frame_id": BASE}, "child_frame_id": OPTICAL,
            "transform": {"translation": dict(zip("xyz", t.tolist())),
                          "rotation": dict(zip("xyzw", quaternion(r)))}}]})
        objects = [{"id": f"{name}/{i}", "class": o["class"], "name": o["name"], "fit": o["fit"]}
                   for i, o in enumerate(labels["objects"], start=1)]
        info = {"header": {"stamp": stamp(T0), "frame_id": OPTICAL}, "height": h, "width": w,
                "distortion_model": "plumb_bob", "d": [0.0] * 5,
                "k": [k["fx"], 0.0, k["cx"], 0.0, k["fy"], k["cy"], 0.0, 0.0, 1.0],
                "r": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
                "p": [k["fx"], 0.0, k["cx"], 0.0, 0.0, k["fy"], k["cy"], 0.0, 0.0, 0.0, 1.0, 0.0],
                "binning_x": 0, "binning_y": 0,
                "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}}
        data = compressed_depth(mm)
        base_points = p.reshape(-1, 3) @ r.T + t
        for a, obj in enumerate(objects, start=1):
            t0 = T0 + (a - 1) * ATTEMPT_NS + 10**6
            event = lambda e: message(EVENTS, "std_msgs/msg/String", e[0], {"data": json.dumps(e[1])})
            event((t0, {"event": "attempt_start", "attempt": a, "scenario": labels["scenario"],
                        "objects": objects}))
            message(INFO, "sensor_msgs/msg/CameraInfo", t0 + 10**6, info)
            t_depth = t0 + 2 * 10**8
            message(DEPTH, "sensor_msgs/msg/CompressedImage", t_depth, {
                "header": {"stamp": stamp(t_depth), "frame_id": OPTICAL},
                "format": "16UC1; compressedDepth png", "data": data})
            on = (mask.reshape(-1) == a)
            centre = base_points[on].mean(axis=0) if on.any() else np.array([0.5, 0.0, 0.05])
            event((t0 + 10**9, {"event": "grasp", "attempt": a, "frame": BASE,
                                "position": centre.tolist(), "orientation_xyzw": [1.0, 0.0, 0.0, 0.0],
                                "width": 0.08}))
            event((t0 + ATTEMPT_NS - 2 * 10**6, {"event": "attempt_end", "attempt": a, "object_id": obj["id"]}))
        out.finish()


def main():
    labels = json.load(open(os.path.join(HERE, "labels.json")))["frames"]
    summary = {}
    for name, lab in labels.items():
        frame = os.path.join(HERE, "sources", name)
        k = json.load(open(os.path.join(frame, "camera.json")))
        mm = read_depth(os.path.join(frame, "depth.png"))
        p = points(mm, k)
        valid = mm > 0
        n, d = fit_plane(p[valid])
        pose = calibration(p, n, d)
        mask = masks(frame, lab, mm, p)
        stem = name.replace("/", "-")
        write_log(os.path.join(HERE, stem + ".mcap"), stem, lab, mm, k, pose, mask, p)
        Image.fromarray(mask).save(os.path.join(HERE, stem + ".mask.png"), optimize=True)
        tilt = float(np.degrees(np.arccos(abs(n[2]))))
        summary[stem] = {"width": int(mm.shape[1]), "height": int(mm.shape[0]),
                         "camera_height_m": round(float(-d), 4), "tilt_deg": round(tilt, 1),
                         "mask_pixels": [int((mask == a).sum()) for a in range(1, len(lab["objects"]) + 1)]}
        print(stem, summary[stem])
    with open(os.path.join(HERE, "frames.json"), "w") as f:
        json.dump(summary, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
