#!/usr/bin/env bash
# After reviewing proofs-notes/TRUSTED_BASE.md for a change to trusted code, set its hash line
# to the one tests/tidy.rs computes.
set -euo pipefail
cd "$(dirname "$0")/.."
line=$(cargo test --release --test integration tidy::trusted_base_hash_lock 2>&1 | grep -o 'trusted-tree sha256: [0-9a-f]*' | head -1 || true)
if [ -z "$line" ]; then echo "hash lock already current"; exit 0; fi
sed -i "s/^trusted-tree sha256: [0-9a-f]*$/$line/" proofs-notes/TRUSTED_BASE.md
echo "set: $line"
