#!/usr/bin/env bash
# Installs what building and testing hjrl needs on a fresh machine; quick when already done.
#  - m4: needed to build GMP/MPFR from source for inari's `gmp` feature (exp, sin, ...).
#  - protoc (protobuf-compiler): candle-onnx, the ONNX reader of `hjrl import onnx`, compiles
#    the ONNX protobuf schema at build time.
#  - .venv with numpy, safetensors and scipy: the independent numpy reference solver, the
#    Python export path and `hjrl import grid` (files written by np.save and
#    scipy.io.savemat) are exercised by the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
missing=""
command -v m4 >/dev/null 2>&1 || missing="$missing m4"
command -v protoc >/dev/null 2>&1 || missing="$missing protobuf-compiler"
if [ -n "$missing" ]; then
  echo "setup: installing$missing" >&2
  # shellcheck disable=SC2086 # $missing is a list of packages
  if [ "$(id -u)" = 0 ]; then apt-get update -qq && apt-get install -y -qq $missing >/dev/null
  else sudo apt-get update -qq && sudo apt-get install -y -qq $missing >/dev/null; fi
fi
if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import numpy, safetensors, scipy" 2>/dev/null; then
  echo "setup: creating .venv with numpy, safetensors and scipy" >&2
  [ -x .venv/bin/python ] || python3 -m venv .venv
  .venv/bin/pip install -q --disable-pip-version-check numpy safetensors scipy
fi
