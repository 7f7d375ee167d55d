"""The undecided area of a 3D sign hint, split by another solver's value.

Usage: .venv/bin/python scripts/split_undecided.py HINT.sign.hint OTHER_VALUE.npy

Reads an `hjrl/sign-hint/v1` file (proofs-notes/sign_hints.md) of a problem whose grid has two
clamped axes and a periodic third one (the Air3D and Dubins presets), and an array of another
solver's value on the same nodes or on a refinement of them by an integer factor r per axis
((n - 1) r + 1 nodes on a clamped axis, n r on the periodic one, the same r on every axis; C order;
`scripts/compare_air3d.py` saves hj_reachability's as OUT.hj_reachability.npy on the hint's
nodes, `scripts/hj_air3d.py` on a refinement). Each undecided leaf is classed by the other
value's trilinear interpolant at its 8 corners: wholly inside (every corner negative), wholly
outside (every corner positive) or straddling its zero level; prints each class's area as a
percentage of the cells. Nothing here is trusted: it is an experiment (about 100 s for a
depth-3 hint of 2.9M tokens).
"""

import struct
import sys

import numpy as np


def interpolant(v, r):
    """The trilinear interpolant of `v` in the coarse grid's index units (axes 0, 1 clamped,
    axis 2 periodic; `v` on the coarse nodes refined r times)."""
    nodes = v.shape

    def at(p):
        axes = []
        for k in range(3):
            s = p[k] * r
            if k == 2:
                s = s % nodes[2]
                c = min(int(np.floor(s)), nodes[2] - 1)
                axes.append((c, (c + 1) % nodes[2], s - c))
            else:
                s = min(max(s, 0.0), nodes[k] - 1.0)
                c = min(int(np.floor(s)), nodes[k] - 2)
                axes.append((c, c + 1, s - c))
        acc = 0.0
        for corner in range(8):
            w, idx = 1.0, []
            for k, (c, c1, f) in enumerate(axes):
                upper = corner >> k & 1
                w *= f if upper else 1.0 - f
                idx.append(c1 if upper else c)
            acc += w * v[tuple(idx)]
        return acc

    return at


def main():
    data = open(sys.argv[1], "rb").read()
    if data[:8] != b"HJRLSGN1":
        sys.exit(f"{sys.argv[1]}: not an hjrl/sign-hint/v1 file")
    n, _, count, tokens, _ = struct.unpack("<IIQQQ", data[8:40])
    tok = np.frombuffer(data, dtype=np.uint8, count=tokens, offset=40)
    v = np.load(sys.argv[2])
    fine = (v.shape[0] - 1, v.shape[1] - 1, v.shape[2])
    cells = None
    for r in range(1, 9):
        cells = (fine[0] // r, fine[1] // r, fine[2] // r)
        if all(c * r == f for c, f in zip(cells, fine)) and cells[0] * cells[1] * cells[2] == count:
            break
        cells = None
    if n != 3 or cells is None:
        sys.exit(f"the hint has {count} cells of dimension {n}; the value's grid has {fine} cells")
    at = interpolant(v, r)
    area = {"inside": 0.0, "outside": 0.0, "straddling": 0.0}
    t = 0
    for flat in range(count):
        j = (flat // (cells[1] * cells[2]), flat // cells[2] % cells[1], flat % cells[2])
        stack = [(0, (0, 0, 0))]
        while stack:
            level, local = stack.pop()
            token = tok[t]
            t += 1
            if token == 3:
                for child in reversed(range(8)):
                    stack.append((level + 1, tuple(2 * local[k] + (child >> k & 1) for k in range(3))))
            elif token == 0:
                s = 1.0 / (1 << level)
                vs = [at([j[k] + (local[k] + (c >> k & 1)) * s for k in range(3)]) for c in range(8)]
                key = "inside" if max(vs) < 0 else "outside" if min(vs) > 0 else "straddling"
                area[key] += s**3
    if t != tokens:
        sys.exit(f"the trees hold {t} tokens, the header says {tokens}")
    total = sum(area.values())
    for key, a in area.items():
        print(f"{key}: {100 * a / count:.2f}%")
    print(f"undecided: {100 * total / count:.2f}%")


if __name__ == "__main__":
    main()
