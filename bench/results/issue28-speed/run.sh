#!/bin/sh
# Before (main at 9941cc1) and after (this branch), interleaved pool by pool, the time limit in
# CPU seconds (ab.py).  Run from the worktree's root:  bench/results/issue28-speed/run.sh OUT PART
#   PART: routes (seeds 0-17), heldout (seeds 18-35), tsptw, first (the first generator's)
set -e
out=$1; part=$2
here=bench/results/issue28-speed
before=/tmp/before-9941cc1
if [ ! -d $before/components ]; then mkdir -p $before && git archive 9941cc1 components | tar -x -C $before; fi
py=".venv/bin/python $here/ab.py $before/components"
seeds() { for s in $(seq $1 $2); do for k in day chains; do echo "$k-$3-$s"; done; done; }
mkdir -p $out
case $part in
  routes)  nice -n 10 $py 1 $(seeds 0 17 100) > $out/routes-100-1s.txt
           nice -n 10 $py 2 $(seeds 0 17 200) > $out/routes-200-2s.txt ;;
  heldout) nice -n 10 $py 1 $(seeds 18 35 100) > $out/heldout-100-1s.txt
           nice -n 10 $py 2 $(seeds 18 35 200) > $out/heldout-200-2s.txt ;;
  tsptw)   nice -n 10 $py 2 $(.venv/bin/python -c "
from opportune.components.bench import tsptw
print(' '.join(f'tsptw:{i.family}-{i.name}' for i in tsptw.instances()))") > $out/tsptw-2s.txt ;;
  first)   nice -n 10 $py 2 $(for n in 20 30 50 100 200; do for s in 0 1 2; do echo gen:wide-$n-$s; done; done) > $out/wide-2s.txt
           nice -n 10 $py 1 $(for n in 20 30 50; do for s in 0 1 2; do echo gen:office-$n-$s; echo gen:wide-$n-$s; done; done) > $out/large-1s.txt ;;
esac
