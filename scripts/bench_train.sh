#!/usr/bin/env bash
# The trainer side by side with PyTorch on this machine (issue 16): hjrl's TD step
# (`cargo bench --bench train`) and the same step in plain PyTorch on the CPU
# (scripts/bench_train_torch.py), SIREN (256, 256), batch 8192. Installs torch into .venv
# when it is missing (a large download: PyPI's wheel brings CUDA libraries it does not use
# here). Not run by the tests. HJRL_BENCH_STEPS sets the timed steps of both (default 20).
set -euo pipefail
cd "$(dirname "$0")/.."
steps="${HJRL_BENCH_STEPS:-20}"
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -c "import torch" 2>/dev/null || .venv/bin/pip install --quiet torch
echo "== hjrl (candle), 2 threads"
HJRL_BENCH_STEPS="$steps" cargo bench --bench train 2>/dev/null | grep "train step"
echo "== PyTorch, 1 and 2 threads"
.venv/bin/python scripts/bench_train_torch.py certificates/problems/di2d-stage2.json --steps "$steps"
.venv/bin/python scripts/bench_train_torch.py certificates/problems/di2d-stage2.json --steps "$steps" --hidden 128 128
