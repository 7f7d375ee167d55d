#!/usr/bin/env python3
"""Independent reference implementation of the paper's semi-Lagrangian iteration (numpy).

A straightforward vectorized re-implementation, written from the paper (eq.
"bellman-discrete-stationary") and proofs-notes/semantics.md, sharing no code with hjrl.
It handles 2D linear systems x' = A x + B u (the double integrator presets), the travel cost
(infinite horizon: synchronous value iteration from V = 0 until the sup change is below the
tolerance or the iteration cap; finite horizon: K = T/dt steps from V = 0) and the reach cost
(R <- min(l, opt_u R(next)) from R = l).

    reference_solver.py PROBLEM.json OUT.npy [--time]

--time prints the seconds the iteration loop took (the benchmark compares it with hjrl).
"""
import json
import sys
import time
from fractions import Fraction

import numpy as np


def dec(s):
    return float(Fraction(s))


def main():
    prob = json.load(open(sys.argv[1]))
    out = sys.argv[2]
    kind = prob["system"]["kind"]
    if kind == "double_integrator":
        A = np.array([[0.0, 1.0], [0.0, 0.0]])
        B = np.array([[0.0], [1.0]])
    elif kind == "linear":
        A = np.array([[dec(x) for x in r] for r in prob["system"]["a"]])
        B = np.array([[dec(x) for x in r] for r in prob["system"]["b"]])
    else:
        sys.exit("reference_solver.py handles 2D systems only")
    axes = prob["grid"]["axes"]
    assert len(axes) == 2
    lo = np.array([dec(a["lo"]) for a in axes])
    hi = np.array([dec(a["hi"]) for a in axes])
    n = np.array([a["nodes"] for a in axes])
    h = (hi - lo) / (n - 1)
    g0 = lo[0] + np.arange(n[0]) * h[0]
    g1 = lo[1] + np.arange(n[1]) * h[1]
    X0, X1 = np.meshgrid(g0, g1, indexing="ij")
    lam, dt = dec(prob["lambda"]), dec(prob["dt"])
    gamma = np.exp(-lam * dt)
    w = -np.expm1(-lam * dt) / lam if lam > 0 else dt
    cost = prob["cost"]
    r = dec(cost["radius"])
    coords = cost["coords"]
    Xs = [X0, X1]
    norm = np.sqrt(sum(Xs[k] ** 2 for k in coords))
    reach_mode = prob["mode"] == "reach"
    # per action: cell indices and weights of the clamped Euler foot point
    stencils = []
    for act in prob["controls"]["actions"]:
        u = np.array([dec(x) for x in act])
        f0 = A[0, 0] * X0 + A[0, 1] * X1 + B[0] @ u
        f1 = A[1, 0] * X0 + A[1, 1] * X1 + B[1] @ u
        y0 = np.clip(X0 + dt * f0, lo[0], hi[0])
        y1 = np.clip(X1 + dt * f1, lo[1], hi[1])
        s0 = (y0 - lo[0]) / h[0]
        s1 = (y1 - lo[1]) / h[1]
        c0 = np.minimum(np.floor(s0).astype(int), n[0] - 2)
        c1 = np.minimum(np.floor(s1).astype(int), n[1] - 2)
        t0 = np.clip(s0 - c0, 0.0, 1.0)
        t1 = np.clip(s1 - c1, 0.0, 1.0)
        # flat corner indices and bilinear weights, computed once
        n1 = n[1]
        idx = [(c0 * n1 + c1).ravel(), (c0 * n1 + c1 + 1).ravel(),
               ((c0 + 1) * n1 + c1).ravel(), ((c0 + 1) * n1 + c1 + 1).ravel()]
        wts = [((1 - t0) * (1 - t1)).ravel(), ((1 - t0) * t1).ravel(),
               (t0 * (1 - t1)).ravel(), (t0 * t1).ravel()]
        stencils.append((idx, wts))

    def interp(V, st):
        idx, wts = st
        flat = V.ravel()
        out = wts[0] * flat[idx[0]]
        for i, w in zip(idx[1:], wts[1:]):
            out += w * flat[i]
        return out.reshape(V.shape)

    opt = np.minimum if reach_mode else np.maximum

    def cont(V):
        best = interp(V, stencils[0])
        for st in stencils[1:]:
            best = opt(best, interp(V, st))
        return best

    t_start = time.perf_counter()
    iterations = 0
    if cost["kind"] == "travel":
        c = w * dec(cost["alpha"]) * np.minimum(0.0, norm - r)
        V = np.zeros(X0.shape)
        if prob["horizon"] == "infinite":
            settings = prob.get("solver", {})
            tol = dec(settings.get("tolerance", "1e-6"))
            cap = settings.get("max_iterations", 2000)
            while iterations < cap:
                Vn = c + gamma * cont(V)
                change = np.max(np.abs(Vn - V))
                V = Vn
                iterations += 1
                if change < tol:
                    break
        else:
            steps = Fraction(prob["horizon"]["finite"]) / Fraction(prob["dt"])
            assert steps.denominator == 1
            for _ in range(int(steps)):
                V = c + gamma * cont(V)
                iterations += 1
    else:
        l = norm - r
        V = l.copy()
        steps = Fraction(prob["horizon"]["finite"]) / Fraction(prob["dt"])
        for _ in range(int(steps)):
            V = np.minimum(l, cont(V))
            iterations += 1
    elapsed = time.perf_counter() - t_start
    np.save(out, V)
    if "--time" in sys.argv:
        print(f"numpy loop: {iterations} iterations, {elapsed:.4f} s")


if __name__ == "__main__":
    main()
