#!/usr/bin/env bash
# The trainer side by side with PyTorch on this machine (issue 16): hjrl's TD step
# (`cargo bench --bench train`) and the same step in plain PyTorch on the CPU
# (scripts/bench_train_torch.py), SIREN (256, 256) and (128, 128), batch 8192.
#   1. the same losses: PyTorch replays hjrl's first steps from hjrl's initial weights on
#      hjrl's batches and prints both losses of every step;
#   2. the step times, in HJRL_BENCH_ROUNDS (default 3) alternating rounds (this machine's
#      throughput drifts by tens of percent from minute to minute: compare within a round).
# Installs torch into .venv when it is missing (a large download: PyPI's wheel brings CUDA
# libraries it does not use here). Not run by the tests. HJRL_BENCH_STEPS sets the timed
# steps of both (default 20).
set -euo pipefail
cd "$(dirname "$0")/.."
steps="${HJRL_BENCH_STEPS:-20}"
rounds="${HJRL_BENCH_ROUNDS:-3}"
problem=certificates/problems/di2d-stage2.json
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -c "import torch" 2>/dev/null || .venv/bin/pip install --quiet torch
.venv/bin/python -c "import safetensors, numpy" 2>/dev/null || .venv/bin/pip install --quiet safetensors numpy
cargo bench --bench train --no-run 2>/dev/null
replay="$(mktemp -d)"
trap 'rm -rf "$replay"' EXIT
echo "== the same losses: PyTorch replays hjrl's first $steps steps"
HJRL_BENCH_STEPS="$steps" HJRL_BENCH_REPLAY="$replay" cargo bench --bench train 2>/dev/null
.venv/bin/python scripts/bench_train_torch.py "$problem" --replay "$replay"
for r in $(seq "$rounds"); do
  echo "== round $r: hjrl (2 threads), then PyTorch (1 and 2 threads)"
  HJRL_BENCH_STEPS="$steps" cargo bench --bench train 2>/dev/null | grep "train step"
  .venv/bin/python scripts/bench_train_torch.py "$problem" --steps "$steps"
  .venv/bin/python scripts/bench_train_torch.py "$problem" --steps "$steps" --hidden 128 128
done
