#!/usr/bin/env bash
# Counts the trusted crate's code lines: every .rs file under crates/hjrl-check/src, up to its
# `#[cfg(test)]` module, without blank lines and `//` comment lines (doc comments included).
# With -v, one line per file as well.
set -euo pipefail
cd "$(dirname "$0")/.."
total=0
while IFS= read -r f; do
  n=$(awk '/^#\[cfg\(test\)\]/{exit} { t=$0; sub(/^[ \t]+/, "", t); if (t != "" && substr(t,1,2) != "//") c++ } END {print c+0}' "$f")
  total=$((total + n))
  [ "${1:-}" = -v ] && printf '%6d %s\n' "$n" "$f"
done < <(find crates/hjrl-check/src -name '*.rs' | sort)
echo "trusted code lines (crates/hjrl-check/src, no tests, comments or blank lines): $total"
