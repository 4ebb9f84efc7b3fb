#!/bin/bash
# interleave.sh OUT KIND SIZE SEEDS LIMIT [cpu]: per pool, the scheduler before (/tmp/headpath: main at
# f59efe5) then after (/tmp/newpath: this branch), one after the other, so that both see the same load.
# Each tree is a `git archive` of the commit with opportune/{components,schemas,deploy} linked to it
# and components/entry's files copied in (the package-dir mapping of pyproject.toml).
out=$1; kind=$2; n=$3; seeds=$4; limit=$5; mode=${6:-}
here=$(cd "$(dirname "$0")" && pwd)
for seed in $(seq 0 $((seeds-1))); do
  for v in head new; do
    l=$(cut -d' ' -f1-3 /proc/loadavg)
    r=$(cd /tmp && PYTHONPATH=/tmp/${v}path nice -n 10 /work/wt/schedsolver/.venv/bin/python "$here/one.py" $kind $n $seed $limit $mode)
    echo "{\"code\": \"$v\", \"load\": \"$l\", \"r\": $r}" >> $out
  done
done
