#!/bin/bash
# After training: score the new checkpoint on gh50, then the push benchmark on the 40 held-out
# greenhouse scenes of seed 9001 seen from both aisles.
set -u
cd /work/runs/both17
while [ ! -e train.done ]; do sleep 15; done
./eval.sh new > eval-new.log 2>&1
echo "$(date +%T) push" >> eval-new.log
M=/work/main/models
/usr/bin/time -f "%e s wall %U s user %M KB" ./sgdor push /work/runs/push18b/ho-gh --ranker oracle-exclusive --ranker silhouette --ranker model:$M/sgdor-cpu-aisle-far --ranker model:sgdor-cpu-aisle-both --observation aisle-both-noisy --queries 6 --local-physics --out push-hogh-both > push.log 2>&1
echo "$(date +%T) push done $?" >> eval-new.log
