#!/usr/bin/env python3
"""A plain PyTorch (CPU) implementation of one TD step of hjrl's trainer, for the side-by-side
benchmark `scripts/bench_train.sh` (not used by the tests).

    bench_train_torch.py PROBLEM.json [--steps N] [--threads T ...] [--hidden W W]
    bench_train_torch.py PROBLEM.json --replay DIR

--replay: the same steps as hjrl from its initial weights and on its batches, written by
`HJRL_BENCH_REPLAY=DIR cargo bench --bench train` (DIR/init.safetensors, DIR/batches.f64,
DIR/hjrl.json); prints both losses of every step and their largest relative difference.

The step mirrors src/learn/train.rs on a 2-D linear problem with a travel cost: an iid uniform
batch over the ROI (8192 states), for every action the clamped Euler step and the target
network at all of them in one stacked batch, the TD target opt_u { w h(x) + gamma W_t(x+) },
the MSE loss, backward, Adam, the HJB monitor on the first 1024 states (the input gradient by
autograd) and the soft target update. SIREN: sin(w0 (W y + b)) hidden layers, a linear last
layer, the same initialisation ranges. Prints milliseconds per step for each thread count.
"""

import json
import math
import sys
import time
from fractions import Fraction

import torch


def dec(s):
    return float(Fraction(s))


def siren(widths, w0):
    layers = []
    for k, (fan_in, out) in enumerate(zip(widths[:-1], widths[1:])):
        lin = torch.nn.Linear(fan_in, out)
        lim = 1.0 / fan_in if k == 0 else math.sqrt(6.0 / fan_in) / w0
        torch.nn.init.uniform_(lin.weight, -lim, lim)
        torch.nn.init.uniform_(lin.bias, -lim, lim)
        layers.append(lin)
    return torch.nn.ModuleList(layers)


def forward(layers, w0, z):
    h = z
    for k, lin in enumerate(layers):
        h = lin(h)
        if k + 1 < len(layers):
            h = torch.sin(w0 * h)
    return h


def main():
    args = sys.argv[1:]
    prob = json.load(open(args[0]))
    steps = int(args[args.index("--steps") + 1]) if "--steps" in args else 20
    hidden = [256, 256]
    if "--hidden" in args:
        i = args.index("--hidden")
        hidden = [int(args[i + 1]), int(args[i + 2])]
    threads = [1, 2]
    if "--threads" in args:
        threads = [int(args[args.index("--threads") + 1])]
    replay = args[args.index("--replay") + 1] if "--replay" in args else None
    if replay is not None:
        threads = [2]
    lo = torch.tensor([dec(a["lo"]) for a in prob["grid"]["axes"]])
    hi = torch.tensor([dec(a["hi"]) for a in prob["grid"]["axes"]])
    dt, lam = dec(prob["dt"]), dec(prob["lambda"])
    gamma = math.exp(-lam * dt)
    w = (1 - gamma) / lam
    alpha, radius = dec(prob["cost"]["alpha"]), dec(prob["cost"]["radius"])
    actions = torch.tensor([[dec(x) for x in u] for u in prob["controls"]["actions"]])
    # the double integrator: x' = (x1, u)
    scale, offset = 2.0 / (hi - lo), -(hi + lo) / (hi - lo)
    batch, w0, tau, lr, hjb_n = 8192, 30.0, 0.05, 3e-4, 1024

    def field(x, u):
        return torch.stack([x[:, 1], u[0].expand(x.shape[0])], dim=1)

    def cost(x):
        return w * alpha * torch.clamp(torch.linalg.norm(x, dim=1) - radius, max=0.0)

    for t in threads:
        torch.set_num_threads(t)
        torch.manual_seed(0)
        net = siren([2] + hidden + [1], w0)
        target = siren([2] + hidden + [1], w0)
        target.load_state_dict(net.state_dict())
        opt = torch.optim.Adam(net.parameters(), lr=lr)

        def step(x=None):
            if x is None:
                x = lo + (hi - lo) * torch.rand(batch, 2)
            z = x * scale + offset
            with torch.no_grad():
                nxt = torch.cat([torch.clamp(x + dt * field(x, u), lo, hi) for u in actions])
                wt = forward(target, w0, nxt * scale + offset).view(len(actions), batch)
                tgt = (cost(x) + gamma * wt).min(dim=0).values.unsqueeze(1)
            pred = forward(net, w0, z)
            loss = ((pred - tgt) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            # HJB monitor on the first hjb_n states, the parameters of this step's loss
            zs = z[:hjb_n].clone().requires_grad_(True)
            out = forward(net, w0, zs)
            (gz,) = torch.autograd.grad(out.sum(), zs)
            opt.step()
            with torch.no_grad():
                xs = x[:hjb_n]
                terms = torch.stack(
                    [(gz * scale * field(xs, u)).sum(dim=1) for u in actions]
                )
                best = (cost(xs) / w + terms).min(dim=0).values
                hjb = ((lam * pred[:hjb_n, 0] - best) ** 2).mean()
                for p, q in zip(net.parameters(), target.parameters()):
                    q.mul_(1 - tau).add_(tau * p)
            return loss.item(), hjb.item()

        if replay is not None:
            replay_steps(replay, net, target, step)
            return
        for _ in range(3):
            step()
        t0 = time.perf_counter()
        for _ in range(steps):
            step()
        ms = (time.perf_counter() - t0) * 1e3 / steps
        print(f"pytorch {torch.__version__} step, SIREN {tuple(hidden)}, batch {batch}, "
              f"{t} threads: {ms:.1f} ms/step ({steps} steps)")


def replay_steps(d, net, target, step):
    """hjrl's steps again: its initial weights, its batches; both losses side by side."""
    import numpy as np
    from safetensors.numpy import load_file

    ref = json.load(open(f"{d}/hjrl.json"))
    init = load_file(f"{d}/init.safetensors")
    with torch.no_grad():
        for k, lin in enumerate(net):
            lin.weight.copy_(torch.from_numpy(init[f"layers.{k}.weight"]))
            lin.bias.copy_(torch.from_numpy(init[f"layers.{k}.bias"]))
        target.load_state_dict(net.state_dict())
    xs = np.fromfile(f"{d}/batches.f64", dtype="<f8").reshape(ref["steps"], ref["batch"], -1)
    worst = {"td": 0.0, "hjb": 0.0}
    print("step  td_loss hjrl      td_loss torch     hjb_loss hjrl     hjb_loss torch")
    for i, x in enumerate(xs):
        td, hjb = step(torch.from_numpy(x).float())
        a, b = ref["td_loss"][i], ref["hjb_loss"][i]
        worst["td"] = max(worst["td"], abs(td - a) / abs(a))
        worst["hjb"] = max(worst["hjb"], abs(hjb - b) / abs(b))
        print(f"{i + 1:4d}  {a:.9e}  {td:.9e}  {b:.9e}  {hjb:.9e}")
    print(f"largest relative difference over {ref['steps']} steps: TD loss {worst['td']:.2e}, "
          f"HJB loss {worst['hjb']:.2e}")


if __name__ == "__main__":
    main()
