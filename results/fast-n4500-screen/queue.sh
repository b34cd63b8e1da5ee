#!/usr/bin/env bash
# N_e screen beyond 3500: each finished 3500-episode fast run of training seeds 3-8 (never the
# acceptance seeds 0-2) extended to 4500 episodes (lr held at its final value), alone, 2 threads.
set -u
cd /work/main
PY=/work/main/.venv/bin/python
D=/work/main/runs/screen-4500
for seed in 3 4 5 6 7 8; do for state in causal noncausal; do
  if [ $seed -le 5 ]; then src=/work/main/runs/screen-n/$state-s$seed-3500; else src=/work/main/runs/draws/$state-s$seed; fi
  r=$D/$state-s$seed-4500
  [ -f $r/summary.json ] || { rm -rf $r; $PY -m cdplan train --extend-from $src --rl-episodes 4500 --torch-threads 2 --out $r --no-progress > $r.log 2>&1; }
done; done
echo ALLDONE > $D/done
