#!/usr/bin/env bash
# Submits a sharded check to Slurm: an array of N shard tasks and a combine job that runs
# once all of them succeeded. Prints the combine job's id.
#
#   deploy/slurm-submit.sh CERT N OUTDIR [hjrl-verify flags for every shard]
set -euo pipefail
if [ $# -lt 3 ]; then sed -n '2,6p' "$0" | sed 's/^# \{0,1\}//'; exit 2; fi
cert=$1 n=$2 out=$3
shift 3
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
array=$(sbatch --parsable --array=0-$((n - 1)) --chdir="$PWD" --output="$out/%x-%A_%a.out" \
  "$here/slurm-verify.sbatch" "$cert" "$n" "$out" "$@")
sbatch --parsable --dependency=afterok:"${array%%;*}" --chdir="$PWD" --output="$out/%x-%j.out" \
  "$here/slurm-combine.sbatch" "$out"
