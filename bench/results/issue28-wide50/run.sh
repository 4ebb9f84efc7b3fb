#!/bin/sh
# Before (BEFORE, e.g. main) and after (AFTER, a commit of this branch), interleaved pool by pool, in CPU
# seconds (ab.py).  From the worktree's root:  bench/results/issue28-wide50/run.sh BEFORE AFTER OUT PART
#   PART: wide50 (seeds 0-3, worked on), wide50held (4-11, run once at the end), wide30 (0-15),
#   office (30 and 50, 0-3), routes (day and chains, 30 and 50, 0-3), all at 10 s; tsptw (every kept instance, 2 s)
set -e
before=$1; after=$2; out=$3; part=$4
here=bench/results/issue28-wide50
for c in $before $after; do
  if [ ! -d /tmp/w50-$c/components ]; then mkdir -p /tmp/w50-$c && git archive $c components | tar -x -C /tmp/w50-$c; fi
done
py="nice -n 10 .venv/bin/python $here/ab.py /tmp/w50-$before/components /tmp/w50-$after/components"
mkdir -p $out
case $part in
  wide50) $py 10 $(for s in 0 1 2 3; do echo gen:wide-50-$s; done) > $out/wide50.jsonl ;;
  wide50held) $py 10 $(for s in 4 5 6 7 8 9 10 11; do echo gen:wide-50-$s; done) > $out/wide50-held.jsonl ;;
  wide30) $py 10 $(for s in $(seq 0 15); do echo gen:wide-30-$s; done) > $out/wide30.jsonl ;;
  office) $py 10 $(for n in 30 50; do for s in 0 1 2 3; do echo gen:office-$n-$s; done; done) > $out/office.jsonl ;;
  routes) $py 10 $(for k in day chains; do for n in 30 50; do for s in 0 1 2 3; do echo $k-$n-$s; done; done; done) > $out/routes.jsonl ;;
  tsptw) $py 2 $(.venv/bin/python -c "
from opportune.components.bench import tsptw
print(' '.join(f'tsptw:{i.family}-{i.name}' for i in tsptw.instances()))") > $out/tsptw-2s.jsonl ;;
esac
