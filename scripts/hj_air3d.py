"""hj_reachability's Air3D BRT of an hjrl problem on its grid refined r times.

Usage: .venv/bin/python scripts/hj_air3d.py PROBLEM.json R OUT.npy

Runs hj_reachability's bundled `hj.systems.Air3d` (`hj_air3d`, which `scripts/compare_air3d.py`
calls with R = 1) with the problem's speeds, turn rates, capture radius and horizon, on its box
with (n - 1) R + 1 nodes on each clamped axis and n R on the periodic heading (the problem's
nodes are every R-th node), and saves the final value (C order). `scripts/split_undecided.py`
reads it to split a hint's undecided area by a finer reference (R = 2: 101 x 79 x 100 nodes,
about 2 min here). Installed into .venv by scripts/bench_air3d.sh, not by the tests; nothing
here is trusted.
"""

import json
import sys
import time

import numpy as np


def hj_air3d(p, r=1):
    """hj_reachability's final value of the Air3D problem `p` (parsed JSON) on its grid refined
    r times, and the seconds its solve took."""
    import jax
    import jax.numpy as jnp
    import hj_reachability as hj

    jax.config.update("jax_enable_x64", True)
    assert p["system"]["kind"] == "air3d" and r >= 1
    axes = p["grid"]["axes"]
    periodic = [a.get("boundary", p["grid"].get("boundary", "clamp")) == "periodic" for a in axes]
    assert periodic == [False, False, True], "this script handles a periodic heading only"
    lo = np.array([float(a["lo"]) for a in axes])
    hi = np.array([float(a["hi"]) for a in axes])
    n = [int(a["nodes"]) for a in axes]
    shape = ((n[0] - 1) * r + 1, (n[1] - 1) * r + 1, n[2] * r)
    turn = lambda s: max(abs(float(x)) for x in p[s]["box"]["lo"] + p[s]["box"]["hi"])
    dyn = hj.systems.Air3d(
        evader_speed=float(p["system"]["evader_speed"]),
        pursuer_speed=float(p["system"]["pursuer_speed"]),
        evader_max_turn_rate=turn("controls"),
        pursuer_max_turn_rate=turn("disturbances"),
    )
    grid = hj.Grid.from_lattice_parameters_and_boundary_conditions(
        hj.sets.Box(jnp.array(lo), jnp.array(hi)), shape, periodic_dims=2
    )
    values0 = jnp.linalg.norm(grid.states[..., :2], axis=-1) - float(p["cost"]["radius"])
    settings = hj.SolverSettings.with_accuracy(
        "very_high", hamiltonian_postprocessor=hj.solver.backwards_reachable_tube
    )
    t0 = time.time()
    horizon = float(p["horizon"]["finite"])
    v = hj.step(settings, dyn, grid, 0.0, values0, -horizon, progress_bar=False)
    v = np.asarray(v.block_until_ready())
    return v, time.time() - t0


def main():
    problem_path, r, out_path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    v, seconds = hj_air3d(json.load(open(problem_path)), r)
    print(f"{v.shape}: {seconds:.1f} s")
    np.save(out_path, v)


if __name__ == "__main__":
    main()
