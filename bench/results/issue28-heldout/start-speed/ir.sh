#!/bin/sh
# The instructions the feasibility search alone executes on a pool (callgrind's Ir: the same on a
# loaded machine as on an idle one), for a tree's components/ (COMP) or the installed one:
#   bench/results/issue28-heldout/start-speed/ir.sh [COMP] POOL...
# Each pool's run less the run of a pool the search ends at once (gen:wide-50-3: start-up, imports).
here=$(dirname "$0")
case "$1" in /*) export COMP=$1; shift ;; esac
ir() { nice -n 10 valgrind --tool=callgrind --callgrind-out-file=/dev/null .venv/bin/python "$here/path.py" 500 "$1" 2>&1 | awk '/Collected/ {print $4}'; }
base=$(ir gen:wide-50-3)
for pool in "$@"; do
  all=$(ir "$pool")
  echo "$pool ${COMP:-installed} Ir $all less start-up $base = $((all - base))"
done
