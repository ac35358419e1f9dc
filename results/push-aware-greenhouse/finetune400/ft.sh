#!/bin/bash
# Issue 18, after label.sh (run.sh when it ran) has labelled gh400: fine-tune the aisle
# checkpoint's heads on gh400's push labels (its own training scenes, aisle-noisy observations), at a lower rate, then score it on the
# push labels of gh400's 40 validation scenes and on the push benchmark of the 40 held-out
# greenhouse scenes of seed 9001 (the same 240 queries as results/push-aware-greenhouse/). Run alone.
set -u
B=/work/runs/push18b/sgdor; D=/work/runs/push18b; H=$D/ho-gh
cd /work/main
log() { echo "$(date +%T) $*" >> $D/ft.log; }
log start
OMP_NUM_THREADS=2 /usr/bin/time -f "%e s wall %U s user" $B --threads 2 train $D/gh400 --preset cpu --observation aisle-noisy --rank-target push --init models/sgdor-cpu-aisle --lr 2e-4 --epochs 8 --out $D/sgdor-cpu-push-ft400 >> $D/ft-train.log 2>&1; log train $?
[ -f $H/manifest.json ] || { $B generate --scenes 40 --seed 9001 --preset greenhouse --out $H >> $D/ft.log 2>&1; $B observe $H --name aisle-noisy --views aisle --camera d405 --segmentation noisy >> $D/ft.log 2>&1; log ho $?; }
G="--ranker oracle-exclusive --ranker oracle-mass --ranker silhouette --ranker pushability"
M="--ranker model:models/sgdor-cpu-aisle --ranker model:models/sgdor-cpu-push --ranker model:$D/sgdor-cpu-push-ft400"
$B eval $D/gh400 --variant push --split val --observation aisle-noisy $G $M --out $D/eval-push-aisle.csv >> $D/ft.log 2>&1; log ev-push $?
$B eval $D/gh400 --split val --observation aisle-noisy $G $M --out $D/eval-zbuf-aisle.csv >> $D/ft.log 2>&1; log ev-zbuf $?
P="--ranker oracle-exclusive --ranker model:models/sgdor-cpu-aisle --ranker model:$D/sgdor-cpu-push-ft400"
/usr/bin/time -f "%e s wall %U s user" $B push $H $P --observation aisle-noisy --queries 6 --local-physics --out $D/push-hogh-ft400 >> $D/ft.log 2>&1; log push $?
log end
