#!/bin/bash
# Issue 18: the push-trained checkpoint and its mass-trained control, same data (gh120 aisle-noisy), cpu recipe. Run alone.
D=/work/runs/push18
while pgrep -f "label.sh" >/dev/null || pgrep -f "sgdor-q observe" >/dev/null; do sleep 10; done
cd /work/main
for t in push mass; do
  echo "train $t start $(date +%T)" >> $D/train.log
  OMP_NUM_THREADS=2 /usr/bin/time -v /work/runs/sgdor-q --threads 2 train $D/gh120 --preset cpu --observation aisle-noisy --rank-target $t --out $D/sgdor-cpu-$t >> $D/train-$t.log 2>&1
  echo "train $t end $(date +%T)" >> $D/train.log
done
