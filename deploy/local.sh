#!/usr/bin/env bash
# Sharded checking on one machine: N shards of `hjrl-verify CERT --shard I/N`, J at a time
# (xargs -P), then `hjrl-verify combine`. The same commands the Slurm array and the
# Kubernetes Indexed Job run, one shard per task (deploy/README.md).
#
#   deploy/local.sh CERT N OUTDIR [J] [-- hjrl-verify flags for every shard]
#
# Writes OUTDIR/part.I.json for I = 0..N-1 and OUTDIR/report.json; exits with combine's
# code (0 verified, 1 refuted, 2 input error; a failed shard stops before combine, exit 2).
set -euo pipefail
if [ $# -lt 3 ]; then
  sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'
  exit 2
fi
cert=$1 n=$2 out=$3
shift 3
jobs=1
if [ $# -gt 0 ] && [ "$1" != "--" ]; then jobs=$1; shift; fi
if [ $# -gt 0 ] && [ "$1" = "--" ]; then shift; fi
verify=${HJRL_VERIFY:-hjrl-verify}
mkdir -p "$out"
rm -f "$out"/part.*.json
export cert n out verify
if ! seq 0 $((n - 1)) | xargs -P "$jobs" -I{} \
    "$verify" "$cert" --shard "{}/$n" --partial "$out/part.{}.json" --quiet "$@"; then
  echo "deploy/local.sh: a shard failed; not combining" >&2
  exit 2
fi
exec "$verify" combine "$out"/part.*.json --json "$out/report.json"
