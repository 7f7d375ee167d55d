"""Air3D: hjrl's BRT against hj_reachability's on the same grid, node by node.

Usage: .venv/bin/python scripts/compare_air3d.py PROBLEM.json HJRL_VALUE.npy OUT.json [CELLS.npy]

Runs hj_reachability's Air3D example (its bundled system, `hj.systems.Air3d`) on the grid,
speeds, turn rates, capture radius and horizon of the hjrl problem (a `kind: air3d` problem
with a periodic third axis and `horizon.finite`), then compares the negative sets: IoU,
the nodes inside one and not the other, and the same counts restricted to nodes away from
hj_reachability's zero level (|V_hj| > margin) and away from the clamped boundary, where
the two schemes (semi-Lagrangian on a finite action set vs. hj_reachability's upwind ENO
with Lax-Friedrichs dissipation and its extrapolating boundary) should agree. Writes the
numbers to OUT.json and prints them. Nothing here is trusted: it is an experiment.
With CELLS.npy (`hjrl-verify --cells-out`), also counts the contradictions between the cells
`sign` proved and hj_reachability's BRT: a cell proved inside with a vertex where
V_hj > 0, a cell proved outside with a vertex where V_hj < 0 (every cell, and the cells whose
every vertex is farther than the margin from hj_reachability's zero level and off the
boundary band).
Also saves hj_reachability's grid beside OUT.json (OUT.hj_reachability.npy, C order, the
problem's shape), for `hjrl import grid`. Installed into .venv by scripts/bench_air3d.sh,
not by the tests.
"""

import json
import sys

import numpy as np


def main():
    problem_path, value_path, out_path = sys.argv[1:4]
    cells_path = sys.argv[4] if len(sys.argv) > 4 else None
    import hj_reachability as hj
    from hj_air3d import hj_air3d

    p = json.load(open(problem_path))
    axes = p["grid"]["axes"]
    lo = np.array([float(a["lo"]) for a in axes])
    hi = np.array([float(a["hi"]) for a in axes])
    shape = tuple(int(a["nodes"]) for a in axes)
    v_hj, hj_seconds = hj_air3d(p)

    np.save(out_path.replace(".json", "") + ".hj_reachability.npy", v_hj)
    v = np.load(value_path)
    assert v.shape == v_hj.shape, (v.shape, v_hj.shape)
    ours, theirs = v < 0, v_hj < 0
    inter, union = np.sum(ours & theirs), np.sum(ours | theirs)
    h = (hi - lo) / (np.array(shape) - np.array([1, 1, 0]))
    margin = 2.0 * float(np.max(h[:2]))
    interior = np.zeros(shape, bool)
    interior[2:-2, 2:-2, :] = True
    away = interior & (np.abs(v_hj) > margin)
    out = {
        "grid": list(shape),
        "hj_reachability_seconds": round(hj_seconds, 3),
        "hj_reachability_version": getattr(hj, "__version__", "unknown"),
        "nodes_negative_hjrl": int(ours.sum()),
        "nodes_negative_hj_reachability": int(theirs.sum()),
        "iou": float(inter / union) if union else 1.0,
        "only_hjrl": int(np.sum(ours & ~theirs)),
        "only_hj_reachability": int(np.sum(theirs & ~ours)),
        "margin": margin,
        "away_nodes": int(away.sum()),
        "away_disagreements": int(np.sum(away & (ours != theirs))),
        "away_iou": float(np.sum(away & ours & theirs) / max(1, np.sum(away & (ours | theirs)))),
    }
    if cells_path:
        out.update(contradictions(np.load(cells_path), v_hj, margin))
    json.dump(out, open(out_path, "w"), indent=2)
    print(json.dumps(out, indent=2))


def contradictions(cells, v_hj, margin):
    """Proved cells against hj_reachability's node values (the heading axis wraps)."""
    n0, n1, n2 = v_hj.shape
    c0, c1, c2 = cells.shape
    assert (c0, c1) == (n0 - 1, n1 - 1) and c2 in (n2 - 1, n2), (cells.shape, v_hj.shape)
    k = np.arange(c2)
    corners = [v_hj[a : a + c0, b : b + c1][:, :, (k + c) % n2] for a in (0, 1) for b in (0, 1) for c in (0, 1)]
    vmax = np.max(corners, axis=0)
    vmin = np.min(corners, axis=0)
    band = np.zeros(cells.shape, bool)
    band[2:-2, 2:-2, :] = True
    away = band & (np.minimum(np.abs(vmin), np.abs(vmax)) > margin) & ((vmin > 0) | (vmax < 0))
    inside, outside = cells == 1, cells == 2
    bad_in = inside & (vmax > 0)
    bad_out = outside & (vmin < 0)
    return {
        "cells": list(cells.shape),
        "cells_inside": int(inside.sum()),
        "cells_outside": int(outside.sum()),
        "cells_undecided": int(np.sum(cells == 0)),
        "cells_mixed": int(np.sum(cells == 3)),
        "inside_with_a_vertex_v_hj_positive": int(bad_in.sum()),
        "outside_with_a_vertex_v_hj_negative": int(bad_out.sum()),
        "away_cells": int(away.sum()),
        "away_contradictions": int(np.sum(away & (bad_in | bad_out))),
    }


if __name__ == "__main__":
    main()
