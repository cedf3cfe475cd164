"""Independent check of a graspcaps trial log with the reference MCAP reader (PyPI `mcap` and
`mcap-ros2-support`): the depth images and joint states must decode, and agree with the contract.

Usage: python check_log.py LOG.mcap EXPECTED_ATTEMPTS
Prints 'python-reader: N passed, M failed' and exits non-zero on any failure.
"""

import json
import struct
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def main(path, expected_attempts):
    checks = []

    def check(name, ok, detail=""):
        checks.append(ok)
        print(("ok   " if ok else "FAIL ") + name + (f": {detail}" if detail else ""))

    depth, joints, events, infos = [], [], [], []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, ros in reader.iter_decoded_messages():
            if channel.topic == "/camera/depth/image_raw":
                depth.append(ros)
            elif channel.topic == "/joint_states":
                joints.append(ros)
            elif channel.topic == "/graspcaps/events":
                events.append(json.loads(ros.data))
            elif channel.topic == "/camera/depth/camera_info":
                infos.append(ros)

    check("depth images decode", len(depth) >= expected_attempts, f"{len(depth)} images")
    if depth:
        img = depth[0]
        check("depth is 16UC1 640x480", (img.encoding, img.width, img.height) == ("16UC1", 640, 480),
              f"{img.encoding} {img.width}x{img.height}")
        check("data is step x height", len(img.data) == img.step * img.height, f"{len(img.data)} bytes")
        mm = struct.unpack(f"<{img.width * img.height}H", bytes(img.data))
        valid = [v for v in mm if v > 0]
        check("most pixels have a reading", len(valid) > 0.8 * len(mm), f"{len(valid)} of {len(mm)}")
        # The median reading of the central 21 x 21 pixels (one pixel may have none: an edge).
        cy, cx = img.height // 2, img.width // 2
        window = sorted(v for r in range(cy - 10, cy + 11) for c in range(cx - 10, cx + 11)
                        if (v := mm[r * img.width + c]) > 0)
        centre = window[len(window) // 2] if window else 0
        check("centre depth is a plausible table distance", 300 < centre < 1500, f"{centre} mm")
    check("joint states decode", len(joints) > 10, f"{len(joints)} messages")
    if joints:
        widths = [js.position[list(js.name).index("gripper_finger_joint")] for js in joints]
        check("gripper width within 0..0.08 m", all(0.0 <= w <= 0.0801 for w in widths),
              f"{min(widths):.4f}..{max(widths):.4f}")
    starts = [e for e in events if e["event"] == "attempt_start"]
    check("attempt_start events", len(starts) == expected_attempts, f"{len(starts)}")
    check("camera info K", bool(infos) and abs(infos[0].k[0] - 570.3422) < 1e-3, f"{infos[0].k[0] if infos else None}")

    failed = checks.count(False)
    print(f"python-reader: {len(checks) - failed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], int(sys.argv[2])))
