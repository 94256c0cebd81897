#!/bin/bash
d=$(pwd)  # the checkout under test; its src/ is run
rm -rf /tmp/bisrun
PYTHONPATH=$d/src timeout 600 riskmpc run scenarios/crossing.yaml --out /tmp/bisrun --no-progress --setting decentralized --set risk.alpha=0.05 --set model.max_yaw_moment=0.1 --set mpc.time_budget_s=10 > /tmp/bisrun.log 2>&1 || exit 125
v=$(python3 -c "import json;print(json.load(open('/tmp/bisrun/summary.json'))['min_point_to_shape_m'])")
echo "$(git rev-parse --short HEAD) $v" >> /tmp/bis.log
python3 -c "import sys; sys.exit(0 if $v < 0.8 else 1)"
