#!/bin/bash
# Issue 18: fine-tune the aisle checkpoint's heads on gh120's push labels (sgdor train --init), then
# score it against the push labels and on the push benchmark of the 40 held-out greenhouse scenes.
# Run alone, with the build of the --init commit.
set -u
D=/work/runs/push18; B=/work/runs/push18/sgdor-ft; H=/work/runs/gh/ho-gh
cd /work/main
log() { echo "$(date +%T) $*" >> $D/ft.log; }
log start
OMP_NUM_THREADS=2 /usr/bin/time -f "%e s wall %U s user" $B --threads 2 train $D/gh120 --preset cpu --observation aisle-noisy --rank-target push --init models/sgdor-cpu-aisle --epochs 8 --out $D/sgdor-cpu-push-ft >> $D/ft-train.log 2>&1; log train $?
G="--ranker oracle-exclusive --ranker oracle-mass --ranker silhouette --ranker pushability --ranker frontal --ranker nearest --ranker random"
M="--ranker model:models/sgdor-cpu-aisle --ranker model:$D/sgdor-cpu-push --ranker model:$D/sgdor-cpu-mass --ranker model:$D/sgdor-cpu-push-ft"
$B eval $D/gh120 --variant push --split val --observation aisle-noisy $G $M --out $D/ev-push-aisle-ft.csv >> $D/ft.log 2>&1; log ev-push $?
$B eval $D/gh120 --split val --observation aisle-noisy $G $M --out $D/ev-zbuf-aisle-ft.csv >> $D/ft.log 2>&1; log ev-zbuf $?
P="--ranker oracle-exclusive --ranker model:models/sgdor-cpu-aisle --ranker model:$D/sgdor-cpu-push-ft"
/usr/bin/time -f "%e s wall %U s user" $B push $H $P --observation aisle-noisy --queries 6 --local-physics --out $D/push-hogh-ft >> $D/ft.log 2>&1; log push $?
log end
