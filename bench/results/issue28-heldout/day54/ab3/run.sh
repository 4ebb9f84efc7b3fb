#!/bin/sh
cd "$(dirname "$0")/../../../../.."  # the worktree with the exchange applied
py="nice -n 10 .venv/bin/python bench/results/issue28-speed/ab.py /tmp/exch-main/components"
seeds() { for s in $(seq $1 $2); do for k in day chains; do echo "$k-$3-$s"; done; done; }
uptime > /tmp/ab3/load.txt
$py 1 $(seeds 0 71 100) > /tmp/ab3/routes-100-1s.txt
uptime >> /tmp/ab3/load.txt
$py 2 $(seeds 0 71 200) > /tmp/ab3/routes-200-2s.txt
uptime >> /tmp/ab3/load.txt
$py 1 day-100-41 day-100-41 day-100-41 > /tmp/ab3/recheck-100.txt
$py 2 day-200-26 day-200-26 day-200-26 day-200-54 day-200-54 day-200-54 > /tmp/ab3/recheck-200.txt
uptime >> /tmp/ab3/load.txt
echo DONE >> /tmp/ab3/load.txt
