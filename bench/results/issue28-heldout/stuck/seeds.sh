#!/bin/sh
# The feasibility search alone, random seeds 0-7 (5 CPU s each), on the hard and the
# previously-hurt pools, for each copy of components/ named (one run at a time, nice):
#   bench/results/issue28-heldout/stuck/seeds.sh OUT NAME=/tmp/COPY/components ...
set -e
out=$1; shift
pools="chains-100-61 chains-100-56 chains-100-39 chains-100-5 chains-200-19 chains-200-34 chains-200-10 day-200-54"
for side in "$@"; do
  name=${side%%=*}; comp=${side#*=}
  echo "# $name $(uptime)" >> $out
  COMP=$comp nice -n 10 .venv/bin/python bench/results/issue28-heldout/refine-7fac61b/seeds_alone.py 5 8 $pools | sed "s/^/$name /" >> $out
  echo "# $name end $(uptime)" >> $out
done
