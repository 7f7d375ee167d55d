#!/usr/bin/env bash
# Runs every fuzz target for $1 seconds (default 30) from its seeds; fails on any finding.
set -euo pipefail
cd "$(dirname "$0")"
secs="${1:-30}"
export RUSTFLAGS="-Ctarget-cpu=haswell"
cargo fuzz build --sanitizer none
# seed folders that may be empty (git does not keep empty folders)
mkdir -p seeds/bellman seeds/soundness seeds/cert seeds/npy seeds/safetensors seeds/network seeds/combine
for t in $(sed -n 's/^name = "\(.*\)"$/\1/p' Cargo.toml | grep -v hjrl-fuzz); do
  # the seed folders of each target kind (fuzz/README.md); the parsers also read the
  # committed certificates, problems and the bad-input catalogue
  seeds="$(case $t in
    npy_parse) echo seeds/npy ../certificates/good ../certificates/bad;;
    safetensors_parse) echo seeds/safetensors ../certificates/bad;;
    foreign_parse) echo seeds/npy ../certificates/bad;;
    bellman_differential) echo seeds/bellman;;
    checker_soundness) echo seeds/soundness;;
    partial_combine) echo seeds/combine;;
    network_soundness|gradient_soundness|box_hint_soundness) echo seeds/network;;
    *) echo seeds/cert ../certificates/problems ../certificates/good ../certificates/bad;;
  esac)"
  mkdir -p "corpus/$t"
  echo "fuzz: $t for ${secs}s"
  # shellcheck disable=SC2086 # $seeds is a list of folders
  cargo fuzz run --sanitizer none "$t" "corpus/$t" $seeds -- -max_total_time="$secs" 2>&1 \
    | grep -E "^(Done|==|SUMMARY|thread|.*panicked)" || true
  if ls "artifacts/$t"/{crash,timeout,oom,leak}-* >/dev/null 2>&1; then
    echo "fuzz: $t found: $(ls artifacts/$t/{crash,timeout,oom,leak}-* 2>/dev/null)"; exit 1
  fi
done
