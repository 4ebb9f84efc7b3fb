#!/bin/bash
# The simulated ROS 2 robot's CPU, alone on a /clock at HZ (default 100), over 10 s of wall time,
# as a share of one core.  From a checkout with the ros2 extra:
#   bench/results/ros2-simrobot-executor/measure.sh [HZ]
here=$(dirname "$0")
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-77}
.venv/bin/python "$here/clockpub.py" "${1:-100}" & C=$!
.venv/bin/python -m opportune.components.ros2.simrobot --start Home > /dev/null 2>&1 & S=$!
sleep 5
a=$(awk '{print $14+$15}' /proc/$S/stat); b=$(awk '{print $14+$15}' /proc/$C/stat)
sleep 10
a2=$(awk '{print $14+$15}' /proc/$S/stat); b2=$(awk '{print $14+$15}' /proc/$C/stat)
tck=$(getconf CLK_TCK)
echo "simulated robot: $(( 100 * (a2 - a) / tck / 10 )) % of a core; the /clock publisher: $(( 100 * (b2 - b) / tck / 10 )) %"
kill $S $C; wait 2>/dev/null
