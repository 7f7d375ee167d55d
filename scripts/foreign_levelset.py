#!/usr/bin/env python3
"""A value grid from an outside scheme, for `hjrl import grid` (README, "Checking another
tool's value"): the level-set PDE of the double integrator's backward reachable tube, solved
the way ToolboxLS/helperOC and hj_reachability solve it, not by hjrl's semi-Lagrangian
operator.

    V(x, 0) = l(x) = ||x|| - r,   dV/dtau = min(0, min_u grad V . f(x, u)),  f = (v, u), |u| <= 1

(tau is backward time; the "min with zero" makes V the tube's value: V(x, T) < 0 where some
control reaches the target within T). Space: first-order upwind differences for the drift
term v dV/dx, Lax-Friedrichs for -|dV/dv| (dissipation coefficient 1 = max |u|), linear
extrapolation at the grid's edges (ToolboxLS's addGhostExtrapolate). Time: forward Euler at
CFL 0.9. Nodes are np.linspace(lo, hi, n), endpoints included, axes in `indexing="ij"`
order: the conventions of hjrl's grids.

Writes, as the tools themselves would:
  --npy OUT.npy   the final tube only, float32, C order, shape (n_x, n_v) (hj_reachability's
                  `np.save(f, values[-1])`, OptimizedDP's saved V)
  --npy-all OUT.npy  every saved time, float32, shape (n_t, n_x, n_v): hj_reachability's
                  `hj.solve(...)` over several times (time first)
  --mat OUT.mat   helperOC's `data`, shape (n_x, n_v, n_t), float64, column-major (time last;
                  data(:, :, end) is the final tube), through scipy.io.savemat
"""
import argparse
import json

import numpy as np


def axes(problem):
    g = problem["grid"]["axes"]
    return [np.linspace(float(a["lo"]), float(a["hi"]), int(a["nodes"])) for a in g]


def ghosted(v):
    """One ghost layer on every side, linearly extrapolated."""
    p = np.pad(v, 1, mode="edge")
    p[0, :] = 2 * p[1, :] - p[2, :]
    p[-1, :] = 2 * p[-2, :] - p[-3, :]
    p[:, 0] = 2 * p[:, 1] - p[:, 2]
    p[:, -1] = 2 * p[:, -2] - p[:, -3]
    return p


def step_rate(v, vel, dx, dv):
    """dV/dtau = min(0, v dV/dx - |dV/dv|), upwind in x and Lax-Friedrichs in v."""
    p = ghosted(v)
    dxm = (p[1:-1, 1:-1] - p[:-2, 1:-1]) / dx
    dxp = (p[2:, 1:-1] - p[1:-1, 1:-1]) / dx
    dvm = (p[1:-1, 1:-1] - p[1:-1, :-2]) / dv
    dvp = (p[1:-1, 2:] - p[1:-1, 1:-1]) / dv
    # the drift term moves information along +x where v > 0: for dV/dtau = v dV/dx (a
    # leftward-travelling wave in tau where v > 0) the upwind difference is the forward one
    drift = np.where(vel > 0, vel * dxp, vel * dxm)
    mean = 0.5 * (dvm + dvp)
    control = -np.abs(mean) + 0.5 * (dvp - dvm)  # LF: -|p| with dissipation alpha = 1
    return np.minimum(0.0, drift + control)


def solve(problem, saves):
    xs, vs = axes(problem)
    dx, dv = xs[1] - xs[0], vs[1] - vs[0]
    r = float(problem["cost"]["radius"])
    horizon = float(problem["horizon"]["finite"])
    X, Vel = np.meshgrid(xs, vs, indexing="ij")
    value = np.sqrt(X**2 + Vel**2) - r
    dt_max = 0.9 / (np.abs(vs).max() / dx + 1.0 / dv)
    steps = int(np.ceil(horizon / dt_max))
    dt = horizon / steps
    frames, marks = [value.copy()], set(np.linspace(0, steps, saves).round().astype(int)[1:])
    for k in range(1, steps + 1):
        value = value + dt * step_rate(value, Vel, dx, dv)
        if k in marks:
            frames.append(value.copy())
    return np.stack(frames), steps, dt


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("problem")
    ap.add_argument("--npy")
    ap.add_argument("--npy-all")
    ap.add_argument("--mat")
    ap.add_argument("--saves", type=int, default=5, help="time slices kept (first and last included)")
    a = ap.parse_args()
    with open(a.problem) as f:
        problem = json.load(f)
    frames, steps, dt = solve(problem, max(a.saves, 2))
    if a.npy:
        np.save(a.npy, frames[-1].astype(np.float32))
    if a.npy_all:
        np.save(a.npy_all, frames.astype(np.float32))
    if a.mat:
        import scipy.io

        scipy.io.savemat(a.mat, {"data": np.moveaxis(frames, 0, -1), "tau": np.linspace(0, steps * dt, len(frames))})
    inside = int((frames[-1] < 0).sum())
    print(f"level set: {steps} steps of {dt:.6g}, {inside} nodes with V < 0")


if __name__ == "__main__":
    main()
