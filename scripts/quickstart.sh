#!/usr/bin/env bash
# The main job: set up, train DDPG + HER on FetchReach-v4 for 5 epochs (a few minutes on 2 cores),
# and write the learning curve to runs/quickstart/learning_curve.png.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
.venv/bin/herrank train --env FetchReach-v4 --epochs "${EPOCHS:-5}" --seed 0 \
  --run-dir runs/quickstart --force
.venv/bin/herrank eval --run-dir runs/quickstart --episodes 20
echo "learning curve: runs/quickstart/learning_curve.png"
