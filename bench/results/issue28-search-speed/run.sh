#!/bin/sh
# Before (BEFORE, e.g. main) and after (AFTER, a commit of this branch), interleaved pool by pool, 10 CPU s
# (ab.py).  From the worktree's root:  bench/results/issue28-search-speed/run.sh BEFORE AFTER OUT PART
#   PART: wide30 (seeds 0-7), wide50 (0-3), office (30 and 50, 0-3), routes (day and chains, 30 and 50, 0-3)
set -e
before=$1; after=$2; out=$3; part=$4
here=bench/results/issue28-search-speed
for c in $before $after; do
  if [ ! -d /tmp/ss-$c/components ]; then mkdir -p /tmp/ss-$c && git archive $c components | tar -x -C /tmp/ss-$c; fi
done
py="nice -n 10 .venv/bin/python $here/ab.py /tmp/ss-$before/components /tmp/ss-$after/components 10"
mkdir -p $out
case $part in
  wide30) $py $(for s in 0 1 2 3 4 5 6 7; do echo gen:wide-30-$s; done) > $out/wide30.jsonl ;;
  wide50) $py $(for s in 0 1 2 3; do echo gen:wide-50-$s; done) > $out/wide50.jsonl ;;
  office) $py $(for n in 30 50; do for s in 0 1 2 3; do echo gen:office-$n-$s; done; done) > $out/office.jsonl ;;
  routes) $py $(for k in day chains; do for n in 30 50; do for s in 0 1 2 3; do echo $k-$n-$s; done; done; done) > $out/routes.jsonl ;;
esac
