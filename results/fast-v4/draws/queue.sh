#!/usr/bin/env bash
# More draws of the 3500-episode fast on training seeds 6-8 (not acceptance seeds), alone.
set -u
cd /work/main
PY=/work/main/.venv/bin/python
D=/work/main/runs/draws
for seed in 6 7 8; do for state in causal noncausal; do
  r=$D/$state-s$seed
  [ -f $r/summary.json ] || $PY -m cdplan train --preset fast --torch-threads 2 --state $state --seed $seed --out $r --no-progress > $r.log 2>&1
done; done
echo ALLDONE > $D/done
