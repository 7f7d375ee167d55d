#!/usr/bin/env bash
# Air3D (issue 18): hjrl solves and verifies hj_reachability's Air3D example, then
# scripts/compare_air3d.py runs hj_reachability on the same grid and compares the BRTs node
# by node. Installs hj_reachability (and jax) into .venv when it is missing; not run by the
# tests. Usage: bash scripts/bench_air3d.sh [PROBLEM.json] [OUT_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
problem="${1:-certificates/problems/air3d.json}"
out="${2:-out/air3d}"
mkdir -p "$out"
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -c "import hj_reachability" 2>/dev/null || .venv/bin/pip install --quiet hj-reachability
cargo build --release --quiet
echo "== hjrl solve"
/usr/bin/time -f "solve: %e s wall" target/release/hjrl solve "$problem" -o "$out/air3d.cert.json"
echo "== hjrl-verify"
/usr/bin/time -f "verify: %e s wall" target/release/hjrl-verify "$out/air3d.cert.json" --quiet --json "$out/air3d.report.json" --cells-out "$out/cells.npy" || true
grep -o '"verdict": *"[a-z]*"' "$out/air3d.report.json"
echo "== hj_reachability on the same grid"
.venv/bin/python scripts/compare_air3d.py "$problem" "$out/air3d.npy" "$out/compare.json" "$out/cells.npy"
