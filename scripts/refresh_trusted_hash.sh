#!/usr/bin/env bash
# After reviewing proofs-notes/TRUSTED_BASE.md for a change to trusted code, set its hash line
# to the one tests/tidy.rs computes.
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(cargo test --release --test integration tidy::trusted_base_hash_lock 2>&1 || true)
line=$(printf '%s\n' "$out" | grep -o 'trusted-tree sha256: [0-9a-f]*' | head -1 || true)
if [ -z "$line" ]; then
  if printf '%s\n' "$out" | grep -q "test result: ok"; then echo "hash lock already current"; exit 0; fi
  printf '%s\n' "$out" | tail -20; echo "refresh_trusted_hash: the test did not run"; exit 1
fi
sed -i "s/^trusted-tree sha256: [0-9a-f]*$/$line/" proofs-notes/TRUSTED_BASE.md
echo "set: $line"
