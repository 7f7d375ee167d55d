#!/usr/bin/env bash
# Runs every fuzz target for $1 seconds (default 30) from its seeds; fails on any finding.
set -euo pipefail
cd "$(dirname "$0")"
secs="${1:-30}"
export RUSTFLAGS="-Ctarget-cpu=haswell"
cargo fuzz build --sanitizer none
for t in $(sed -n 's/^name = "\(.*\)"$/\1/p' Cargo.toml | grep -v hjrl-fuzz); do
  seeds="seeds/$(case $t in npy_parse) echo npy;; safetensors_parse) echo safetensors;; *) echo cert;; esac)"
  mkdir -p "corpus/$t"
  echo "fuzz: $t for ${secs}s"
  cargo fuzz run --sanitizer none "$t" "corpus/$t" "$seeds" -- -max_total_time="$secs" 2>&1 \
    | grep -E "^(Done|==|SUMMARY|thread|.*panicked)" || true
  if ls "artifacts/$t"/crash-* >/dev/null 2>&1; then
    echo "fuzz: $t found a crash: $(ls artifacts/$t/crash-*)"; exit 1
  fi
done
