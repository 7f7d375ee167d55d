#!/usr/bin/env bash
# One shard of `hjrl-verify` per Slurm array task (deploy/README.md). Submit with
# deploy/slurm-submit.sh, which sets the array size and the dependent combine job:
#
#   deploy/slurm-submit.sh CERT N OUTDIR [hjrl-verify flags for every shard]
#
# Every task reads CERT (and the files it names) from a shared filesystem and writes
# OUTDIR/part.$SLURM_ARRAY_TASK_ID.json atomically.
#SBATCH --job-name=hjrl-shard
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
#SBATCH --output=%x-%A_%a.out
set -euo pipefail
cert=$1 n=$2 out=$3
shift 3
i=${SLURM_ARRAY_TASK_ID:?run under sbatch --array=0-$((n - 1))}
exec "${HJRL_VERIFY:-hjrl-verify}" "$cert" --shard "$i/$n" --partial "$out/part.$i.json" \
  --threads "${SLURM_CPUS_PER_TASK:-1}" --quiet "$@"
