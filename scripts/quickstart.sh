#!/usr/bin/env bash
# The main job, the paper's own task: set up, then train DDPG + HER with oracle experience ranking
# on herrank/AuboDoor-v0 until the 5-epoch mean test success reaches 0.9 (epochs of 10 cycles,
# capped at EPOCHS, default 90), then write the learning curve and a GIF of the learned policy:
#   runs/quickstart/learning_curve.png   runs/quickstart/policy.gif
# `scripts/quickstart.sh fetchreach` runs the quicker smoke example on FetchReach-v4 instead.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
echo "[quickstart] set-up took ${SECONDS} s"
H=.venv/bin/herrank
if [ "${1:-door}" = "fetchreach" ]; then
  $H train --env FetchReach-v4 --epochs "${EPOCHS:-5}" --seed 0 --run-dir runs/quickstart-reach --force
  $H eval --run-dir runs/quickstart-reach --episodes 20
  echo "learning curve: runs/quickstart-reach/learning_curve.png"
  exit 0
fi
$H train --env herrank/AuboDoor-v0 --ranker oracle --n-cycles 10 --epochs "${EPOCHS:-90}" \
  --target-success 0.9 --seed 0 --run-dir runs/quickstart --force
$H eval --run-dir runs/quickstart --episodes 20
$H record --policy runs/quickstart --out runs/quickstart/policy.gif --episodes 2
echo "learning curve: runs/quickstart/learning_curve.png   policy: runs/quickstart/policy.gif"
