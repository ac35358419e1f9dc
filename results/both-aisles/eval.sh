#!/bin/bash
# Scores rankers on the 50 held-out greenhouse scenes (seed 2027) per observation.
#   eval.sh base   every existing ranker (silhouette, ..., the shipped checkpoints)
#   eval.sh new    the checkpoint trained on both aisles
set -euo pipefail
cd /work/runs/both17
S=./sgdor
M=/work/main/models
if [ "$1" = base ]; then
  R="--ranker oracle-mass --ranker oracle-mass-observed --ranker silhouette --ranker frontal --ranker nearest --ranker random --ranker model:$M/sgdor-cpu --ranker model:$M/sgdor-cpu-aisle --ranker model:$M/sgdor-cpu-aisle-far"
else
  R="--ranker model:sgdor-cpu-aisle-both"
fi
for obs in aisle-both-noisy aisle-both-gt aisle-noisy complete; do
  o=ev-$1-$obs
  [ -e $o.csv ] && continue
  echo "$(date +%T) eval $1 $obs"
  q=""; [ $obs = complete ] && q="--queries-of aisle-both-noisy"
  /usr/bin/time -f "%e s %M KB" $S eval gh50 $R --observation $obs $q --out $o.csv --per-query pq-$1-$obs.csv > $o.log 2>&1
done
echo "$(date +%T) eval $1 done"
