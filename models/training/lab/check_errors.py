#!/usr/bin/env python3
"""Issue 32's bad input for finetune.py, on the files of a loop run (`loop_test.sh` calls it after
`check_loop.py`):

    check_errors.py WORK

WORK is measure.sh's scratch folder: lab.safetensors (the exported attempts), replay.safetensors
(the original dataset's format) and tuned/graspcaps.onnx. Each case runs finetune.py on a file made
wrong in one way and checks that it stops with a non-zero status and one line naming the file and
the problem (no Python traceback), and that nothing was written over the model it started from.
Exits non-zero naming the first case that did not. One case is train.py's: continuing the shipped
network (rebuilt by from_onnx.py) on a file of another object split.
"""
import hashlib
import os
import shutil
import subprocess
import sys

import onnx
from safetensors import safe_open
from safetensors.numpy import load_file, save_file

here = os.path.dirname(os.path.abspath(__file__))
training = os.path.join(here, "..")
finetune = os.path.join(training, "finetune.py")
train_py = os.path.join(training, "train.py")
root = os.path.join(training, "..", "..")


def fail(message):
    raise SystemExit(f"check_errors.py: {message}")


def digest(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def refused(case, args, names, says, script=finetune, epochs=("--epochs", "1")):
    """`script` (finetune.py) with `args` exits non-zero, without a traceback, its message naming
    `names` and saying `says`."""
    run = subprocess.run([sys.executable, script, *args, *epochs], capture_output=True, text=True,
                         cwd=training)
    err = run.stderr.strip()
    name = os.path.basename(script)
    if run.returncode == 0:
        fail(f"{case}: {name} succeeded (stdout: {run.stdout[-400:]!r})")
    if "Traceback" in err:
        fail(f"{case}: {name} crashed instead of naming the problem:\n{err[-1500:]}")
    last = err.splitlines()[-1] if err else ""
    if names not in last or says not in last:
        fail(f"{case}: {name}'s message {last!r} does not name {names!r} and say {says!r}")
    print(f"  {case}: {last}")


def with_metadata(src, dst, **changes):
    with safe_open(src, "np") as f:
        meta = dict(f.metadata())
    meta.update(changes)
    save_file(load_file(src), dst, metadata=meta)


def main():
    work = sys.argv[1]
    data = os.path.join(work, "lab.safetensors")
    replay = os.path.join(work, "replay.safetensors")
    tuned = os.path.join(work, "tuned", "graspcaps.onnx")
    bad = os.path.join(work, "bad")
    shutil.rmtree(bad, ignore_errors=True)
    os.makedirs(bad)
    out = os.path.join(bad, "out")
    common = ["--from", tuned, "--out", out]

    refused("the original dataset given as attempts", ["--data", replay, *common], replay, "format")
    older = os.path.join(bad, "attempts-0.safetensors")
    with_metadata(data, older, format="graspcaps-attempts-0")
    refused("attempts of another version", ["--data", older, *common], older, "format")
    other = os.path.join(bad, "other-classes.safetensors")
    with safe_open(data, "np") as f:
        classes = f.metadata()["classes"]
    with_metadata(data, other, classes=classes.replace('"box"', '"crate"'))
    refused("attempts whose classes differ from the model's", ["--data", other, *common], other, "classes")
    cut = os.path.join(bad, "cut.safetensors")
    with open(data, "rb") as f:
        whole = f.read()
    with open(cut, "wb") as f:
        f.write(whole[: len(whole) // 2])
    refused("attempts cut off mid-write", ["--data", cut, *common], cut, "cut off")
    held = os.path.join(bad, "all-held-out.safetensors")
    tensors = load_file(data)
    tensors["split"] = tensors["split"] * 0 + 1
    with safe_open(data, "np") as f:
        save_file(tensors, held, metadata=f.metadata())
    refused("attempts all held out", ["--data", held, *common], held, "no training attempts")
    refused("an attempts file as the replay set", ["--data", data, "--replay", data, *common], data, "--replay")

    garbage = os.path.join(bad, "garbage.onnx")
    with open(garbage, "wb") as f:
        f.write(b"not a model\x00\xff" * 64)
    refused("a start model that is not ONNX", ["--data", data, "--from", garbage, "--out", out], garbage,
            "not a readable ONNX model")
    bare = os.path.join(bad, "no-contract.onnx")
    m = onnx.load(tuned)
    del m.metadata_props[:]
    onnx.save(m, bare)
    refused("a start model without the contract", ["--data", data, "--from", bare, "--out", out], bare,
            "not a graspcaps model")

    refused("a device that is not one", ["--data", data, *common, "--device", "abacus"], "--device abacus",
            "not a torch device")

    import torch

    if not torch.cuda.is_available():
        refused("a GPU asked for where torch sees none", ["--data", data, *common, "--device", "cuda"],
                "--device cuda", "sees no GPU")

    own = os.path.join(bad, "own")
    os.makedirs(own)
    start = os.path.join(own, "graspcaps.onnx")
    shutil.copy(tuned, start)
    before = digest(start)
    refused("an output folder holding the start model", ["--data", data, "--from", start, "--out", own], own,
            "would write over")
    if digest(start) != before:
        fail("finetune.py refused but the model it starts from changed")
    if os.path.exists(out):
        fail(f"{out}: a refused fine-tune wrote its output folder")

    # train.py continuing the shipped network on a file whose object split is another seed's: the
    # objects the network held out would be trained on (the replay set, its split seed changed).
    ckpt = os.path.join(bad, "shipped-ckpt")
    subprocess.run([sys.executable, os.path.join(training, "from_onnx.py"),
                    "--onnx", os.path.join(root, "models", "graspcaps.onnx"),
                    "--metrics", os.path.join(training, "logs", "graspcaps-metrics.json"),
                    "--fixture", os.path.join(root, "tests", "data", "model", "graspcaps-parity.safetensors"),
                    "--out", ckpt], check=True, capture_output=True, cwd=training)
    with safe_open(replay, "np") as f:
        seed = f.metadata()["seed"]
    reseeded = os.path.join(bad, "replay-another-split.safetensors")
    with_metadata(replay, reseeded, seed=str(int(seed) + 1))
    refused("train.py continuing a network on another object split",
            ["--data", reseeded, "--arch", "graspcaps", "--out", os.path.join(bad, "train-out"),
             "--classify-from", os.path.join(ckpt, "graspcaps.pt")], reseeded, "object split",
            script=train_py, epochs=("--epochs", "999", "0"))
    print("check_errors.py: every bad input refused with its file named")


if __name__ == "__main__":
    main()
