"""GraspCaps (paper section 3) and its ablated baseline, in PyTorch.

Shapes: input points [B, 1024, 3] (normalised, canonical Morton order). Outputs, all per point i of
the input: reconstruction [B, 1024, 3], quaternion [B, 1024, 4] (x, y, z, w; unit), quality
[B, 1024] in [0, 1], width [B, 1024] in metres; plus class scores [B, 8] (capsule norms for
GraspCaps, softmax probabilities for the baseline).

A GraspCaps built with `geometry=True` also takes the segment's metric geometry [B, 6]
(`segment_geometry`): the input normalisation hides how big the segment is and how high above the
table it lies, so a box's lid and a plate look alike. The six numbers, standardised by statistics
of the training views kept in the network (`geometry_mean`, `geometry_std`), join the embedding at
the capsule FC layer; the grasp heads see them through the capsules.
"""

import torch
import torch.nn as nn
import torch.nn.functional as F

from presets import CLASSES, GEOMETRY, MAX_OPENING, POINTS, PRESETS  # noqa: E402  (torch-free, for card.py)


def segment_geometry(metres, normal=(0.0, 0.0, 1.0), offset=0.0):
    """The geometry of segments [B, N, 3] (metres): heights h = n . p + offset above the table plane
    (the simulator's table is z = 0 in the base frame), and with q = p - h n the point in the plane:
    the highest and lowest height, their difference, the square roots of the two largest
    eigenvalues of the covariance of q (the spreads along the table), and the log of the input
    normalisation's scale (the largest absolute coordinate after centring on (mean x, mean y,
    (min z + max z) / 2)). Float64 inside; [B, 6] as the input dtype."""
    p = metres.double()
    n = torch.tensor(normal, dtype=torch.float64)
    h = p @ n + offset
    q = p - h[..., None] * n
    q = q - q.mean(dim=1, keepdim=True)
    ev = torch.linalg.eigvalsh(q.transpose(1, 2) @ q / p.shape[1])  # ascending
    lo, hi = p[..., 2].min(dim=1).values, p[..., 2].max(dim=1).values
    centre = torch.stack((p[..., 0].mean(1), p[..., 1].mean(1), (lo + hi) / 2), dim=1)
    scale = (p - centre[:, None, :]).abs().flatten(1).max(dim=1).values
    top, bottom = h.max(dim=1).values, h.min(dim=1).values
    g = torch.stack((top, bottom, top - bottom, ev[:, 2].clamp(min=0).sqrt(), ev[:, 1].clamp(min=0).sqrt(), scale.clamp(min=1e-9).log()), 1)
    return g.to(metres.dtype)


def knn(x, k):
    """Indices of the k nearest neighbours of every point; x: [B, C, N] -> [B, N, k]."""
    inner = -2 * torch.matmul(x.transpose(2, 1), x)
    sq = torch.sum(x ** 2, dim=1, keepdim=True)
    neg_dist = -sq - inner - sq.transpose(2, 1)
    return neg_dist.topk(k=k, dim=-1)[1]


def edge_features(x, k):
    """DGCNN edge features (x_j - x_i, x_i): [B, C, N] -> [B, 2C, N, k]."""
    b, c, n = x.shape
    idx = knn(x, k)
    base = torch.arange(0, b, device=x.device).view(-1, 1, 1) * n
    idx = (idx + base).view(-1)
    xt = x.transpose(2, 1).contiguous()
    neigh = xt.view(b * n, -1)[idx, :].view(b, n, k, c)
    centre = xt.view(b, n, 1, c).expand(-1, -1, k, -1)
    return torch.cat((neigh - centre, centre), dim=3).permute(0, 3, 1, 2).contiguous()


class EdgeConv(nn.Module):
    def __init__(self, cin, cout, k):
        super().__init__()
        self.k = k
        self.conv = nn.Sequential(nn.Conv2d(2 * cin, cout, 1, bias=False), nn.BatchNorm2d(cout), nn.LeakyReLU(0.2))

    def forward(self, x):
        return self.conv(edge_features(x, self.k)).max(dim=-1)[0]


class Dgcnn(nn.Module):
    """Feature extraction: four EdgeConv layers, concatenated, shared MLP, max-pooled."""

    def __init__(self, k, edge, emb, stride=1):
        super().__init__()
        self.stride = stride
        chans = [3] + list(edge)
        self.layers = nn.ModuleList(EdgeConv(chans[i], chans[i + 1], k) for i in range(4))
        self.mlp = nn.Sequential(nn.Conv1d(sum(edge), emb, 1, bias=False), nn.BatchNorm1d(emb), nn.LeakyReLU(0.2))

    def forward(self, pts):
        x = pts[:, :: self.stride, :].transpose(2, 1)
        feats = []
        for layer in self.layers:
            x = layer(x)
            feats.append(x)
        return self.mlp(torch.cat(feats, dim=1)).max(dim=-1)[0]


def squash(s, dim=-1):
    n2 = (s ** 2).sum(dim=dim, keepdim=True)
    return n2 / (1 + n2) * s / torch.sqrt(n2 + 1e-8)


class Capsules(nn.Module):
    """FC (sigmoid) -> primary capsules -> class capsules by routing by agreement (3 iterations)."""

    def __init__(self, emb, fc, primary, digit, classes=len(CLASSES), iterations=3, extra=0):
        super().__init__()
        self.np, self.dp = primary
        self.fc = nn.Linear(emb + extra, fc)
        self.primary = nn.Linear(fc, self.np * self.dp)
        self.W = nn.Parameter(0.05 * torch.randn(1, self.np, classes, digit, self.dp))
        self.classes, self.iterations = classes, iterations

    def forward(self, feat, extra=None):
        if extra is not None:
            feat = torch.cat((feat, extra), dim=1)
        u = squash(self.primary(torch.sigmoid(self.fc(feat))).view(-1, self.np, self.dp))
        u_hat = torch.matmul(self.W, u[:, :, None, :, None]).squeeze(-1)  # [B, np, classes, digit]
        b = torch.zeros(u_hat.shape[:3], device=feat.device)
        for i in range(self.iterations):
            c = F.softmax(b, dim=2)
            v = squash((c.unsqueeze(-1) * u_hat).sum(dim=1))  # [B, classes, digit]
            if i < self.iterations - 1:
                b = b + (u_hat * v.unsqueeze(1)).sum(dim=-1)
        return v


def head(cin, hidden, out):
    return nn.Sequential(nn.Linear(cin, hidden[0]), nn.LeakyReLU(0.2), nn.Linear(hidden[0], hidden[1]), nn.LeakyReLU(0.2), nn.Linear(hidden[1], out))


class Heads(nn.Module):
    """Reconstruction, quaternion, quality and width heads; output i belongs to input point i."""

    def __init__(self, cin, hidden):
        super().__init__()
        self.recon = head(cin, hidden, POINTS * 3)
        self.quat = head(cin, hidden, POINTS * 4)
        self.quality = head(cin, hidden, POINTS)
        self.width = head(cin, hidden, POINTS)

    def forward(self, z):
        recon = self.recon(z).view(-1, POINTS, 3)
        quat = F.normalize(self.quat(z).view(-1, POINTS, 4), dim=-1)
        quality = torch.sigmoid(self.quality(z))
        width = MAX_OPENING * torch.sigmoid(self.width(z))
        return recon, quat, quality, width


class GraspCaps(nn.Module):
    def __init__(self, preset="cpu", geometry=False):
        super().__init__()
        p = PRESETS[preset]
        self.preset, self.geometry = preset, geometry
        self.features = Dgcnn(p["k"], p["edge"], p["emb"], p["feature_stride"])
        self.capsules = Capsules(p["emb"], p["caps_fc"], p["primary"], p["digit"], extra=len(GEOMETRY) if geometry else 0)
        self.heads = Heads(len(CLASSES) * p["digit"], p["head"])
        if geometry:
            self.register_buffer("geometry_mean", torch.zeros(len(GEOMETRY)))
            self.register_buffer("geometry_std", torch.ones(len(GEOMETRY)))

    def forward(self, pts, target=None, geometry=None):
        extra = None
        if self.geometry:
            if geometry is None:
                raise ValueError("a geometry network needs the segment geometry")
            extra = (geometry - self.geometry_mean) / self.geometry_std
        v = self.capsules(self.features(pts), extra)
        scores = v.norm(dim=-1)
        # The winning capsule (by norm, or the true class while training) is kept, the rest masked.
        winner = scores.argmax(dim=1) if target is None else target
        mask = F.one_hot(winner, len(CLASSES)).to(v.dtype).unsqueeze(-1)
        recon, quat, quality, width = self.heads((v * mask).flatten(1))
        return scores, recon, quat, quality, width

    def trunk(self):
        return [self.features, self.capsules]


class Baseline(nn.Module):
    """The paper's ablation: the same network without the capsule layer. A DGCNN classifier
    (MLP 512 -> 256 -> 8) whose 256-wide hidden layer feeds the same four heads."""

    def __init__(self, preset="cpu"):
        super().__init__()
        p = PRESETS[preset]
        self.preset = preset
        self.features = Dgcnn(p["k"], p["edge"], p["emb"], p["feature_stride"])
        self.hidden = nn.Sequential(nn.Linear(p["emb"], 512), nn.LeakyReLU(0.2), nn.Linear(512, 256), nn.LeakyReLU(0.2))
        self.classify = nn.Linear(256, len(CLASSES))
        self.heads = Heads(256, p["head"])

    geometry = False

    def forward(self, pts, target=None, geometry=None):
        h = self.hidden(self.features(pts))
        scores = F.softmax(self.classify(h), dim=1)
        recon, quat, quality, width = self.heads(h)
        return scores, recon, quat, quality, width

    def trunk(self):
        return [self.features, self.hidden, self.classify]


def build(arch, preset, geometry=False):
    if geometry and arch != "graspcaps":
        raise SystemExit(f"{arch}: only GraspCaps takes the segment geometry")
    return GraspCaps(preset, geometry) if arch == "graspcaps" else Baseline(preset)


def widen(model, source_state):
    """A geometry GraspCaps from a checkpoint's state dict without geometry: the same network, its
    capsule FC given zero weights for the geometry columns (so it starts as the same function)."""
    state = dict(source_state)
    w = state["capsules.fc.weight"]
    state["capsules.fc.weight"] = torch.cat((w, torch.zeros(w.shape[0], len(GEOMETRY), dtype=w.dtype)), dim=1)
    state["geometry_mean"], state["geometry_std"] = model.geometry_mean, model.geometry_std
    model.load_state_dict(state)
