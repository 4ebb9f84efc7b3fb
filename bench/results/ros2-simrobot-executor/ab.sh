#!/bin/bash
# A/B: the ROS 2 demo from checkout BEFORE (A) and AFTER (B), each with its own .venv, interleaved,
# with HOGS busy loops beside it.  ab.sh N HOGS; results in /tmp/r2/ (ab-hHOGS.txt, the recordings).
BEFORE=${BEFORE:-/work/main}; AFTER=${AFTER:-/work/wt/ros2}
N=$1; H=$2; mkdir -p /tmp/r2; out=/tmp/r2/ab-h$H.txt; : > $out
hogs=(); for h in $(seq 1 $H); do python3 -c "while True: pass" & hogs+=($!); done
for i in $(seq 1 $N); do
  for side in A B; do
    dir=$BEFORE; [ $side = B ] && dir=$AFTER
    cd $dir
    tag=ab$side$i$H
    OPPORTUNE_DATA_DIR=/tmp/r2/d$tag ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=$((100+i)) timeout 600 .venv/bin/python -m opportune.components.cli demo --deployment ros2 --robot r$tag --recording /tmp/r2/$tag.mcap > /tmp/r2/o$tag.txt 2>&1
    echo "$side $i rc $? $(grep -E '^  t[0-9]' /tmp/r2/o$tag.txt | awk '{print $1":"$2}' | tr '\n' ' ') | $(grep -o 'mission time .* of wall time' /tmp/r2/o$tag.txt)" >> $out
  done
done
kill ${hogs[@]}
