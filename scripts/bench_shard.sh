#!/usr/bin/env bash
# Sharded proving and checking of one preset on this machine: `hjrl solve --no-prove`, then
# `hjrl prove` unsharded and as N shards + merge (the merged sign hint compared byte for byte),
# then `hjrl-verify` unsharded and as N shards one after another + combine (the reports
# compared row by row). Prints every wall time; a shard's time is what one cluster task takes.
#
#   bash scripts/bench_shard.sh PRESET N [OUTDIR]      (e.g. pdi4d-41 4)
set -euo pipefail
cd "$(dirname "$0")/.."
preset=$1 n=$2 out=${3:-/tmp/hjrl-bench-shard}
bin=target/release
rm -rf "$out" && mkdir -p "$out/whole" "$out/sharded"
since() { awk -v a="$1" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.2f", b - a }'; }
t() { local s=$EPOCHREALTIME; "$@" >/dev/null; since "$s"; }
echo "solve: $(t $bin/hjrl solve certificates/problems/$preset.json -o $out/whole/c.cert.json --no-prove --quiet) s"
cp $out/whole/c.cert.json $out/whole/c.npy $out/whole/c.policy.npy $out/sharded/
echo "prove, unsharded: $(t $bin/hjrl prove $out/whole/c.cert.json --quiet) s"
for i in $(seq 0 $((n - 1))); do
  echo "prove, shard $i/$n: $(t $bin/hjrl prove $out/sharded/c.cert.json --shard $i/$n --partial $out/sharded/proof.$i.json --quiet) s"
done
echo "prove --merge: $(t $bin/hjrl prove $out/sharded/c.cert.json --merge $out/sharded/proof.*.json --quiet) s"
cmp $out/whole/c.sign.hint $out/sharded/c.sign.hint && echo "merged sign hint: byte for byte the unsharded one"
s=$EPOCHREALTIME; $bin/hjrl-verify $out/whole/c.cert.json --json $out/whole.json --quiet || true
echo "verify, unsharded: $(since "$s") s"
for i in $(seq 0 $((n - 1))); do
  echo "verify, shard $i/$n: $(t $bin/hjrl-verify $out/whole/c.cert.json --shard $i/$n --partial $out/part.$i.json --quiet) s"
done
s=$EPOCHREALTIME; $bin/hjrl-verify combine $out/part.*.json --json $out/combined.json --quiet || true
echo "combine: $(since "$s") s"
python3 - "$out/whole.json" "$out/combined.json" <<'PY'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
same = a["checks"] == b["checks"] and a["verdict"] == b["verdict"]
print(f"verdict {a['verdict']}; combined report equal to the unsharded one: {same}")
sys.exit(0 if same else 1)
PY
