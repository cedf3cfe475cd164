#!/usr/bin/env python3
"""A stand-in for a lab's own objects: eight kitchen meshes, one per class, of shapes no built-in
object or procedural family has (a teapot, a pear, a pepper mill, a square plate, a spatula, a
gabled milk carton, a rolling pin, a footed square bowl). Writes `meshes/*.obj` (metres, z up,
closed surfaces; a part of an object is its own closed surface) and `lab.toml`, the catalogue that
`simulate --catalog lab.toml --only-catalog` reads. Standard library only; rerun to regenerate
(byte for byte). The fine-tuning measurement (`measure.sh`) simulates trials of these objects.
"""
import math
import os

HERE = os.path.dirname(os.path.abspath(__file__))
N = 32  # segments around


class Mesh:
    def __init__(self):
        self.v = []
        self.f = []

    def vert(self, p):
        self.v.append(tuple(float(c) for c in p))
        return len(self.v)  # OBJ indices start at 1

    def quad(self, a, b, c, d):
        self.f.append((a, b, c))
        self.f.append((a, c, d))

    def write(self, path):
        with open(path, "w") as out:
            for x, y, z in self.v:
                out.write(f"v {x:.5f} {y:.5f} {z:.5f}\n")
            for a, b, c in self.f:
                out.write(f"f {a} {b} {c}\n")


def revolve(m, profile, n=N, sx=1.0, sy=1.0, square=0.0):
    """A closed surface of revolution about z of the profile [(r, z)], which starts and ends on the
    axis (r = 0), outside counter-clockwise. `square` > 0 pushes the section towards a square
    (a superellipse of exponent 2 + 8 * square)."""
    def ring_point(r, z, t):
        c, s = math.cos(t), math.sin(t)
        if square > 0:
            e = 2.0 / (2.0 + 8.0 * square)
            c = math.copysign(abs(c) ** e, c)
            s = math.copysign(abs(s) ** e, s)
        return (r * c * sx, r * s * sy, z)

    bottom = m.vert((0.0, 0.0, profile[0][1]))
    top_z = profile[-1][1]
    rings = []
    for r, z in profile[1:-1]:
        rings.append([m.vert(ring_point(r, z, 2 * math.pi * k / n)) for k in range(n)])
    top = m.vert((0.0, 0.0, top_z))
    first = rings[0]
    for k in range(n):
        m.f.append((bottom, first[(k + 1) % n], first[k]))
    for a, b in zip(rings, rings[1:]):
        for k in range(n):
            k1 = (k + 1) % n
            m.quad(a[k], a[k1], b[k1], b[k])
    last = rings[-1]
    for k in range(n):
        m.f.append((top, last[k], last[(k + 1) % n]))


def tube(m, p0, p1, r, n=16):
    """A closed cylinder from p0 to p1."""
    d = [b - a for a, b in zip(p0, p1)]
    length = math.sqrt(sum(c * c for c in d))
    w = [c / length for c in d]
    helper = (0.0, 0.0, 1.0) if abs(w[2]) < 0.9 else (1.0, 0.0, 0.0)
    u = cross(w, helper)
    u = [c / math.sqrt(sum(x * x for x in u)) for c in u]
    v = cross(w, u)

    def at(base, t, rr):
        return [base[i] + rr * (math.cos(t) * u[i] + math.sin(t) * v[i]) for i in range(3)]

    a = [m.vert(at(p0, 2 * math.pi * k / n, r)) for k in range(n)]
    b = [m.vert(at(p1, 2 * math.pi * k / n, r)) for k in range(n)]
    ca, cb = m.vert(p0), m.vert(p1)
    for k in range(n):
        k1 = (k + 1) % n
        m.quad(a[k], a[k1], b[k1], b[k])
        m.f.append((ca, a[k1], a[k]))
        m.f.append((cb, b[k], b[k1]))


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def torus_arc(m, centre, radius, r, start, end, n=20, k=12):
    """A closed tube bent on a vertical arc in the x-z plane (a handle), capped at both ends."""
    cx, cy, cz = centre
    rings = []
    for i in range(n + 1):
        t = start + (end - start) * i / n
        # centreline point and its frame: w along the arc, u outwards, v along y
        p = (cx + radius * math.cos(t), cy, cz + radius * math.sin(t))
        u = (math.cos(t), 0.0, math.sin(t))
        v = (0.0, 1.0, 0.0)
        rings.append([m.vert([p[j] + r * (math.cos(2 * math.pi * q / k) * u[j]
                                          + math.sin(2 * math.pi * q / k) * v[j]) for j in range(3)])
                      for q in range(k)])
    for a, b in zip(rings, rings[1:]):
        for q in range(k):
            q1 = (q + 1) % k
            m.quad(a[q], a[q1], b[q1], b[q])
    for ring, t, first in ((rings[0], start, True), (rings[-1], end, False)):
        c = m.vert((cx + radius * math.cos(t), cy, cz + radius * math.sin(t)))
        for q in range(k):
            q1 = (q + 1) % k
            m.f.append((c, ring[q1], ring[q]) if first else (c, ring[q], ring[q1]))


def box(m, lo, hi):
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    p = [m.vert(c) for c in [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
                             (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]]
    for a, b, c, d in [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]:
        m.quad(p[a], p[b], p[c], p[d])


def teapot():
    m = Mesh()
    body = [(0, 0)] + [(0.062 * math.sin(math.pi * (0.08 + 0.84 * i / 12)) + 0.01, 0.105 * i / 12)
                       for i in range(13)] + [(0.025, 0.112), (0.012, 0.122), (0, 0.122)]
    revolve(m, body)
    torus_arc(m, (-0.07, 0.0, 0.055), 0.032, 0.007, math.pi / 2 - 0.2, 3 * math.pi / 2 + 0.2)
    tube(m, (0.05, 0.0, 0.035), (0.1, 0.0, 0.085), 0.009)
    return m


def pear():
    m = Mesh()
    prof = [(0, 0)]
    for i in range(1, 20):
        t = i / 20
        z = 0.11 * t
        r = 0.036 * math.sin(math.pi * t) ** 0.8 + 0.012 * math.sin(math.pi * t) * (1 - t) * 2
        prof.append((max(r, 0.004), z))
    prof.append((0, 0.11))
    revolve(m, prof)
    tube(m, (0.0, 0.0, 0.105), (0.004, 0.0, 0.125), 0.0025, n=8)
    return m


def pepper_mill():
    m = Mesh()
    prof = [(0, 0), (0.028, 0.0), (0.028, 0.03), (0.02, 0.08), (0.024, 0.14), (0.026, 0.17),
            (0.018, 0.185), (0.004, 0.19), (0, 0.19)]
    revolve(m, prof)
    return m


def square_plate():
    m = Mesh()
    prof = [(0, 0), (0.07, 0), (0.1, 0.012), (0.115, 0.02), (0.112, 0.022), (0.095, 0.013),
            (0.07, 0.006), (0, 0.006)]
    revolve(m, prof, n=48, square=1.0)
    return m


def spatula():
    m = Mesh()
    box(m, (-0.14, -0.006, 0.0), (0.06, 0.006, 0.008))  # handle
    box(m, (0.05, -0.04, 0.0), (0.14, 0.04, 0.003))  # blade
    return m


def milk_carton():
    m = Mesh()
    w, d, h, roof = 0.07, 0.07, 0.16, 0.035
    # a box with a gabled roof (ridge along y) and a fin on the ridge
    x0, x1, y0, y1 = -w / 2, w / 2, -d / 2, d / 2
    p = [m.vert(c) for c in [(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0),
                             (x0, y0, h), (x1, y0, h), (x1, y1, h), (x0, y1, h),
                             (0, y0, h + roof), (0, y1, h + roof)]]
    m.quad(p[0], p[3], p[2], p[1])  # bottom
    m.quad(p[0], p[1], p[5], p[4])  # front
    m.quad(p[2], p[3], p[7], p[6])  # back
    m.quad(p[1], p[2], p[6], p[5])  # right
    m.quad(p[3], p[0], p[4], p[7])  # left
    m.quad(p[5], p[6], p[9], p[8])  # right roof
    m.quad(p[7], p[4], p[8], p[9])  # left roof
    m.f.append((p[4], p[5], p[8]))  # front gable
    m.f.append((p[6], p[7], p[9]))  # back gable
    box(m, (-0.003, y0, h + roof - 0.004), (0.003, y1, h + roof + 0.012))
    return m


def rolling_pin():
    m = Mesh()
    r = 0.028
    tube(m, (-0.11, 0.0, r + 0.001), (0.11, 0.0, r + 0.001), r, n=N)
    tube(m, (-0.2, 0.0, r + 0.001), (-0.1, 0.0, r + 0.001), 0.011)
    tube(m, (0.1, 0.0, r + 0.001), (0.2, 0.0, r + 0.001), 0.011)
    return m


def footed_bowl():
    m = Mesh()
    prof = [(0, 0), (0.035, 0), (0.035, 0.012), (0.05, 0.018), (0.08, 0.04), (0.095, 0.07),
            (0.09, 0.072), (0.075, 0.045), (0.045, 0.026), (0, 0.024)]
    revolve(m, prof, n=48, square=0.6)
    return m


OBJECTS = [
    ("teapot", "mug", teapot, "glossy"),
    ("pear", "sphere", pear, None),
    ("pepper_mill", "vertical_cylinder", pepper_mill, "dark"),
    ("square_plate", "flat", square_plate, None),
    ("spatula", "cutlery", spatula, None),
    ("milk_carton", "box", milk_carton, None),
    ("rolling_pin", "horizontal_cylinder", rolling_pin, None),
    ("footed_bowl", "bowl", footed_bowl, None),
]


def main():
    os.makedirs(os.path.join(HERE, "meshes"), exist_ok=True)
    lines = ["# A stand-in for a lab's own objects (generate.py writes this file and meshes/).", ""]
    for name, cls, make, material in OBJECTS:
        make().write(os.path.join(HERE, "meshes", f"{name}.obj"))
        lines += ["[[object]]", f'id = "{name}"', f'class = "{cls}"', f'mesh = "meshes/{name}.obj"']
        if material:
            lines.append(f'material = "{material}"')
        lines.append("")
    with open(os.path.join(HERE, "lab.toml"), "w") as out:
        out.write("\n".join(lines))


if __name__ == "__main__":
    main()
