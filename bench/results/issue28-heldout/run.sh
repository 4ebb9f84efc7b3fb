#!/bin/sh
# Before (main at a6691b8) and after (this branch, the installed tree), interleaved pool by pool,
# the time limit in CPU seconds (../issue28-speed/ab.py).  From the worktree's root:
#   bench/results/issue28-heldout/run.sh OUT PART
#   PART: routes (seeds 0-17: 200 at 2 s, 100 at 1 s), heldout (200, seeds 18-35, 2 s),
#         new (200, seeds 36-53, 2 s: run once, at the end), tsptw (2 s), wide (first generator, wide 200, 2 s)
set -e
out=$1; part=$2
before=/tmp/before-a6691b8
if [ ! -d $before/components ]; then mkdir -p $before && git archive a6691b8 components | tar -x -C $before; fi
py="nice -n 10 .venv/bin/python bench/results/issue28-speed/ab.py $before/components"
seeds() { for s in $(seq $1 $2); do for k in day chains; do echo "$k-$3-$s"; done; done; }
mkdir -p $out
case $part in
  routes)  $py 2 $(seeds 0 17 200) > $out/routes-200-2s.txt
           $py 1 $(seeds 0 17 100) > $out/routes-100-1s.txt ;;
  heldout) $py 2 $(seeds 18 35 200) > $out/heldout-200-2s.txt ;;
  new)     $py 2 $(seeds 36 53 200) > $out/new-200-2s.txt ;;
  tsptw)   $py 2 $(.venv/bin/python -c "
from opportune.components.bench import tsptw
print(' '.join(f'tsptw:{i.family}-{i.name}' for i in tsptw.instances()))") > $out/tsptw-2s.txt ;;
  wide)    $py 2 gen:wide-200-0 gen:wide-200-1 gen:wide-200-2 > $out/wide-200-2s.txt ;;
esac
