#!/bin/sh
# The search with reversals (the installed tree) against main before them (BEFORE, default
# /tmp/rv-main: git archive 467a091 components), interleaved pool by pool, CPU seconds
# (../../issue28-speed/ab.py), nice.  From the repository's root:
#   bench/results/issue28-tsptw-full/reverse/ab.sh OUT PART
#   PART: 100 (second generator, seeds 0-71, 1 s), 200 (seeds 0-71, 2 s), tsptw (every kept
#         instance and the full Dumas and Gendreau sets, 2 s), gen (the first generator's sets
#         as `opportune bench solve` runs them: C and large at 1 s, wide 20-100 at 1 s and 200 at 2 s)
set -e
out=$1; part=$2
before=${BEFORE:-/tmp/rv-main}
if [ ! -d $before/components ]; then mkdir -p $before && git archive 467a091 components | tar -x -C $before; fi
py="nice -n 10 .venv/bin/python bench/results/issue28-speed/ab.py $before/components"
seeds() { for s in $(seq $1 $2); do for k in day chains; do echo "$k-$3-$s"; done; done; }
gen() { for n in $2; do for s in $(seq 0 11); do echo "gen:$1-$n-$s"; done; done; }
mkdir -p $out
case $part in
  100) $py 1 $(seeds 0 71 100) > $out/routes-100-1s.txt ;;
  200) $py 2 $(seeds 0 71 200) > $out/routes-200-2s.txt ;;
  tsptw) $py 2 $(.venv/bin/python -c "
from opportune.components.bench import tsptw
fams = list(tsptw.FAMILIES) + list(tsptw.FULL)
print(' '.join(f'tsptw:{i.family}-{i.name}' for i in tsptw.instances(fams)))") > $out/tsptw-2s.txt ;;
  gen) $py 1 $(gen office "8 9 10 11 12 13 14 15") > $out/setC-1s.txt
       $py 1 $(gen office "20 30 50") > $out/large-1s.txt
       $py 1 $(gen wide "20 30 50 100") > $out/wide-1s.txt
       $py 2 $(gen wide 200) > $out/wide-200-2s.txt ;;
esac
