#!/usr/bin/env bash
# Runs deploy/slurm-submit.sh under a single-node Slurm on this machine (root, Debian's
# slurm-wlm and munge), for CI: installs and starts the daemons if needed, submits an array
# of N shards and the dependent combine job for CERT, waits, and compares combine's report
# with an unsharded run. Exit 0: equal; 1: a job failed or the reports differ; 3: no Slurm
# could be started here (the caller decides whether that is a failure).
#
#   HJRL_VERIFY=target/release/hjrl-verify deploy/slurm-single-node.sh CERT N OUTDIR
set -euo pipefail
if [ $# -lt 3 ]; then sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'; exit 2; fi
cert=$1 n=$2 out=$3
here=$(cd "$(dirname "$0")" && pwd)
verify=${HJRL_VERIFY:-hjrl-verify}
export HJRL_VERIFY="$(cd "$(dirname "$verify")" && pwd)/$(basename "$verify")"
unavailable() { echo "slurm-single-node: $1; Slurm not available here" >&2; exit 3; }

if ! command -v slurmctld >/dev/null 2>&1; then
  [ "$(id -u)" = 0 ] || unavailable "not root, cannot install slurm-wlm"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm >/dev/null 2>&1 \
    || unavailable "apt-get install slurm-wlm failed"
fi
if ! sinfo -h >/dev/null 2>&1; then
  state=${TMPDIR:-/tmp}/hjrl-slurm
  mkdir -p "$state"/{state,spool,log} /run/munge /var/lib/munge /var/log/munge
  host=$(hostname)
  cat > /etc/slurm/slurm.conf <<CONF
ClusterName=hjrl
SlurmctldHost=$host
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
StateSaveLocation=$state/state
SlurmdSpoolDir=$state/spool
SlurmctldLogFile=$state/log/slurmctld.log
SlurmdLogFile=$state/log/slurmd.log
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmUser=root
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
NodeName=$host CPUs=$(nproc) State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
  [ -s /etc/munge/munge.key ] || dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 2>/dev/null
  chmod 400 /etc/munge/munge.key
  pgrep -x munged >/dev/null || munged --force 2>/dev/null || unavailable "munged did not start"
  pgrep -x slurmctld >/dev/null || slurmctld || unavailable "slurmctld did not start"
  pgrep -x slurmd >/dev/null || slurmd || unavailable "slurmd did not start"
  for _ in $(seq 30); do sinfo -h -t idle 2>/dev/null | grep -q idle && break; sleep 1; done
  sinfo -h -t idle | grep -q idle || unavailable "the node did not come up"
fi

rm -rf "$out" && mkdir -p "$out"
job=$(bash "$here/slurm-submit.sh" "$cert" "$n" "$out")
for _ in $(seq 600); do
  squeue -h -j "$job" 2>/dev/null | grep -q . || break
  sleep 1
done
state=$(scontrol show job "$job" 2>/dev/null | grep -o 'JobState=[A-Z]*' || echo "JobState=GONE")
echo "slurm-single-node: combine job $job: $state"
"$HJRL_VERIFY" "$cert" --json "$out/whole.json" --quiet >/dev/null || true
python3 - "$out/report.json" "$out/whole.json" <<'PY'
import json, sys
a, b = (json.load(open(p))["checks"] for p in sys.argv[1:3])
sys.exit(0 if a == b else 1)
PY
echo "slurm-single-node: the array's report equals the unsharded run's ($n shards)"
