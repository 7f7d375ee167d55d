#!/usr/bin/env bash
# The combine step after every shard of deploy/slurm-verify.sbatch succeeded
# (--dependency=afterok): the verdict, the table in the job's output, OUTDIR/report.json.
#SBATCH --job-name=hjrl-combine
#SBATCH --cpus-per-task=1
#SBATCH --time=00:30:00
#SBATCH --output=%x-%j.out
set -euo pipefail
out=$1
exec "${HJRL_VERIFY:-hjrl-verify}" combine "$out"/part.*.json --json "$out/report.json"
