#!/bin/sh
# chain-to-wait (the installed tree) against main (/tmp/before-main: git archive main components),
# interleaved pool by pool, CPU seconds (../../issue28-speed/ab.py).  From the worktree's root:
#   bench/results/issue28-heldout/c61/ab.sh OUT PART      # PART: 100 (1 s), 200 (2 s), tsptw (2 s)
set -e
out=$1; part=$2
py="nice -n 10 .venv/bin/python bench/results/issue28-speed/ab.py /tmp/before-main/components"
seeds() { for s in $(seq $1 $2); do for k in day chains; do echo "$k-$3-$s"; done; done; }
mkdir -p $out
case $part in
  100) $py 1 $(seeds 0 71 100) > $out/routes-100-1s.txt ;;
  200) $py 2 $(seeds 0 71 200) > $out/routes-200-2s.txt ;;
  tsptw) $py 2 $(.venv/bin/python -c "
from opportune.components.bench import tsptw
print(' '.join(f'tsptw:{i.family}-{i.name}' for i in tsptw.instances()))") > $out/tsptw-2s.txt ;;
esac
