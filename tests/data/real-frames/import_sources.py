#!/usr/bin/env python3
"""Copies the real frames this benchmark is made of into `sources/`, as 16-bit PNGs of
millimetres (0 = no reading) with their intrinsics, from where they were found:

- `6dof-graspnet/NAME` (10 isolated objects, 640x480): the project's shared copy of
  NVlabs/6dof-graspnet's `demo/data/NAME.npy` (MIT; see README.md), already a PNG of millimetres;
- `arc/parallel-jaw-N` (2 views of one tote, 640x480, an Intel RealSense SR300): andyzeng/arc-robot-vision
  (Apache-2.0), commit 33c02ba9, `parallel-jaw-grasping/convnet/demo/input-N.depth.png` (16-bit, in
  units of 0.1 mm: the repository's own loaders divide by 10000) with `camera-N.intrinsics.txt`'s
  pinhole; the Amazon Robotics Challenge 2017 system's frames of four objects in a tote;
- `cleargrasp/NNNNNNNNN` (4 cluttered tables, 1280x720, an Intel RealSense D435): Shreeyak/cleargrasp
  (Apache-2.0), commit 0688647e, `data/sample_dataset/real-val/d435/NNNNNNNNN-opaque-depth-img.exr`
  (float32 metres, the frame recorded with the transparent objects swapped for painted, opaque
  copies in the same places) and `NNNNNNNNN-mask.png` (the objects ClearGrasp annotated), with
  `camera_intrinsics.yaml`'s pinhole.

Run once, with the three copies at hand (needs numpy, pypng, Pillow and OpenEXR):

    python3 import_sources.py SHARED_REAL_FRAMES CLEARGRASP_CHECKOUT ARC_CHECKOUT
"""

import json
import os
import shutil
import sys

import numpy as np
import png

HERE = os.path.dirname(os.path.abspath(__file__))
SIXDOF = ["blue_mug", "cheezit", "cylinder", "green_bowl", "mustard", "pepper", "red_mug", "sugar",
          "white_bowl", "white_mug"]
CLEARGRASP = ["000000080", "000000123", "000000130", "000000153"]
CLEARGRASP_COMMIT = "0688647e49380139e440bacbe8562132bb2afbd7"
ARC = [0, 1]
ARC_COMMIT = "33c02ba97097d7a3109736da47f7ded0fc8f19ff"


def write_png16(path, mm):
    h, w = mm.shape
    with open(path, "wb") as f:
        png.Writer(w, h, greyscale=True, bitdepth=16, compression=9).write(f, mm.tolist())


def main(shared, cleargrasp, arc):
    out = os.path.join(HERE, "sources")
    for name in SIXDOF:
        src = os.path.join(shared, "6dof-graspnet", name)
        dst = os.path.join(out, "6dof-graspnet", name)
        os.makedirs(dst, exist_ok=True)
        shutil.copyfile(os.path.join(src, "depth.png"), os.path.join(dst, "depth.png"))
        cam = json.load(open(os.path.join(src, "camera.json")))
        keep = {k: cam[k] for k in ("width", "height", "fx", "fy", "cx", "cy")}
        keep["source"] = cam["source"]
        json.dump(keep, open(os.path.join(dst, "camera.json"), "w"), indent=1)
    import OpenEXR
    import Imath
    import yaml
    d435 = os.path.join(cleargrasp, "data/sample_dataset/real-val/d435")
    k = yaml.safe_load(open(os.path.join(d435, "camera_intrinsics.yaml")))
    for frame in CLEARGRASP:
        dst = os.path.join(out, "cleargrasp", frame)
        os.makedirs(dst, exist_ok=True)
        exr = OpenEXR.InputFile(os.path.join(d435, f"{frame}-opaque-depth-img.exr"))
        win = exr.header()["dataWindow"]
        w, h = win.max.x + 1, win.max.y + 1
        metres = np.frombuffer(exr.channel("R", Imath.PixelType(Imath.PixelType.FLOAT)), dtype=np.float32)
        metres = metres.reshape(h, w)
        mm = np.where(np.isfinite(metres) & (metres > 0), np.round(metres * 1000.0), 0).astype(np.uint16)
        write_png16(os.path.join(dst, "depth.png"), mm)
        shutil.copyfile(os.path.join(d435, f"{frame}-mask.png"), os.path.join(dst, "cleargrasp-mask.png"))
        cam = {"width": w, "height": h, "fx": k["fx"], "fy": k["fy"], "cx": k["cx"], "cy": k["cy"],
               "source": {"repo": "Shreeyak/cleargrasp", "commit": CLEARGRASP_COMMIT,
                          "paths": [f"data/sample_dataset/real-val/d435/{frame}-opaque-depth-img.exr",
                                    f"data/sample_dataset/real-val/d435/{frame}-mask.png",
                                    "data/sample_dataset/real-val/d435/camera_intrinsics.yaml"],
                          "licence": "Apache-2.0 (repository LICENSE)",
                          "camera": k["camera_name"]}}
        json.dump(cam, open(os.path.join(dst, "camera.json"), "w"), indent=1)
    import_arc(arc, out)


def import_arc(arc, out):
    from PIL import Image
    demo = os.path.join(arc, "parallel-jaw-grasping/convnet/demo")
    for n in ARC:
        dst = os.path.join(out, "arc", f"parallel-jaw-{n}")
        os.makedirs(dst, exist_ok=True)
        tenths = np.array(Image.open(os.path.join(demo, f"input-{n}.depth.png"))).astype(np.float64)
        write_png16(os.path.join(dst, "depth.png"), np.round(tenths / 10.0).astype(np.uint16))
        k = np.loadtxt(os.path.join(demo, f"camera-{n}.intrinsics.txt"))
        h, w = tenths.shape
        cam = {"width": w, "height": h, "fx": float(k[0, 0]), "fy": float(k[1, 1]),
               "cx": float(k[0, 2]), "cy": float(k[1, 2]),
               "source": {"repo": "andyzeng/arc-robot-vision", "commit": ARC_COMMIT,
                          "paths": [f"parallel-jaw-grasping/convnet/demo/input-{n}.depth.png",
                                    f"parallel-jaw-grasping/convnet/demo/camera-{n}.intrinsics.txt"],
                          "licence": "Apache-2.0 (repository LICENSE; README: 'released under the Apache License v2.0')",
                          "camera": "Intel RealSense SR300 (the repository's loaders: 'Depth range of Intel RealSense SR300')",
                          "read_as": "16-bit PNG in units of 0.1 mm (the repository divides by 10000 for metres), rounded to millimetres"}}
        json.dump(cam, open(os.path.join(dst, "camera.json"), "w"), indent=1)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], sys.argv[3])
