#!/usr/bin/env bash
# N_e screen on training seeds 3-5 (never the acceptance seeds 0-2): fast (2500) alone with two
# threads, then the same run extended to 3000 and to 3500 episodes (lr held at its final value).
set -u
cd /work/snap4
export PYTHONPATH=/work/snap4
PY=/work/main/.venv/bin/python
D=/work/main/runs/screen-n
for seed in 3 4 5; do for state in causal noncausal; do
  r=$D/$state-s$seed
  [ -f $r/summary.json ] || $PY -m cdplan train --preset fast --torch-threads 2 --state $state --seed $seed --out $r --no-progress > $r.log 2>&1
  [ -f $r-3000/summary.json ] || $PY -m cdplan train --extend-from $r --rl-episodes 3000 --torch-threads 2 --out $r-3000 --no-progress > $r-3000.log 2>&1
  [ -f $r-3500/summary.json ] || $PY -m cdplan train --extend-from $r-3000 --rl-episodes 3500 --torch-threads 2 --out $r-3500 --no-progress > $r-3500.log 2>&1
done; done
echo ALLDONE > $D/done
