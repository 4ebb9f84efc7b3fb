#!/bin/bash
# interleave.sh OUT KIND SIZE FIRST_SEED LAST_SEED LIMIT: per pool, the route bound off then on, one right
# after the other (one.py, each in a process of its own), so that both see the same load; the load
# average before each solve is written beside it.
out=$1; kind=$2; n=$3; first=$4; last=$5; limit=$6
here=$(cd "$(dirname "$0")" && pwd)
for seed in $(seq "$first" "$last"); do
  for side in off on; do
    l=$(cut -d' ' -f1-3 /proc/loadavg)
    r=$(nice -n 10 "$here/../../../.venv/bin/python" "$here/one.py" $side $kind $n $seed $limit)
    echo "{\"load\": \"$l\", \"r\": $r}" >> "$out"
  done
done
