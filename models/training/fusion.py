"""How much the geometry that the input contract normalises away would add to a model's class: an
analysis, not part of the shipped pipeline.

    python fusion.py MODEL.onnx VIEWS.safetensors [--threads N] > figures.txt

The network sees each segment centred and scaled into [-1, 1]^3 (docs/model.md), so it cannot see
how big the segment is or how high above the table it lies. For every view of the file (e.g. a
`graspcaps dataset --no-labels` file of many pile views) this takes the model's class scores
(onnxruntime, one permutation: the file's) and the segment's geometry in metres (the table is
z = 0 in the simulator's base frame): highest and lowest point, height, the two spreads in the
table plane, log of the normalisation scale. It fits a multinomial logistic regression (torch,
L-BFGS, L2 1e-3, standardised features) on the training split and prints the held-out accuracy,
isolated and pile views apart, of the network alone, of the geometry alone and of the two
together.
"""

import argparse

import numpy as np
import onnxruntime as ort
import torch
from safetensors.numpy import load_file

import train


def scores(model, d, threads):
    so = ort.SessionOptions()
    if threads:
        so.intra_op_num_threads = threads
    s = ort.InferenceSession(model, so, providers=["CPUExecutionProvider"])
    points = d["points"]
    geo = None
    if len(s.get_inputs()) == 2:  # a geometry model (docs/model.md), fed as train.py feeds it
        geo = train.with_geometry({k: torch.from_numpy(d[k]) for k in ("points", "scale", "centre")})["geometry"].numpy()

    def feeds(i):
        f = {"points": points[i : i + 32]}
        if geo is not None:
            f["geometry"] = geo[i : i + 32]
        return f

    return np.concatenate([s.run(["scores"], feeds(i))[0] for i in range(0, len(points), 32)])


def geometry(d):
    pts = d["points"] * d["scale"][:, None, None] + d["centre"][:, None, :]
    z = pts[..., 2]
    xy = pts[..., :2] - pts[..., :2].mean(1, keepdims=True)
    ev = np.sort(np.linalg.eigvalsh(np.einsum("nki,nkj->nij", xy, xy) / xy.shape[1]), axis=1)
    top, bottom = z.max(1), z.min(1)
    return np.stack([top, bottom, top - bottom, np.sqrt(ev[:, 1]), np.sqrt(ev[:, 0]), np.log(d["scale"])], 1)


def fit(x, y, classes, l2=1e-3):
    x = torch.from_numpy(x).double()
    y = torch.from_numpy(y).long()
    w = torch.zeros(x.shape[1], classes, dtype=torch.float64, requires_grad=True)
    b = torch.zeros(classes, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.LBFGS([w, b], max_iter=500, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = torch.nn.functional.cross_entropy(x @ w + b, y) + l2 * (w**2).sum()
        loss.backward()
        return loss

    opt.step(closure)
    return lambda z: (torch.from_numpy(z).double() @ w + b).argmax(1).numpy()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("model")
    ap.add_argument("views")
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args()
    d = load_file(args.views)
    sc = scores(args.model, d, args.threads)
    geo = geometry(d)
    lab, pile = d["label"], d["pile"]
    tr, te = d["split"] == 0, d["split"] == 1
    classes = sc.shape[1]

    def report(name, pred):
        cells = []
        for s, m in (("all", te), ("isolated", te & (pile == 0)), ("pile", te & (pile == 1))):
            cells.append(f"{s} {100 * np.mean(pred[m] == lab[m]):.1f}% of {m.sum()}")
        print(f"{name}: " + ", ".join(cells))

    print(f"# fusion.py {args.model} {args.views}: held-out views, a logistic regression fitted on the {tr.sum()} training views")
    report("network", sc.argmax(1))
    for name, x in (("geometry alone", geo), ("network + geometry", np.concatenate([np.log(sc + 1e-3), geo], 1))):
        mu, sd = x[tr].mean(0), x[tr].std(0) + 1e-9
        predict = fit((x[tr] - mu) / sd, lab[tr], classes)
        report(name, predict((x - mu) / sd))


if __name__ == "__main__":
    main()
