#!/bin/bash
# Issue 18 evaluation: label-gain agreement on gh120's validation scenes, then the push benchmark on the 40 held-out greenhouse scenes of seed 9001 (aisle-noisy observations for the rankers).
D=/work/runs/push18; B=/work/runs/sgdor-q; H=/work/runs/gh/ho-gh
cd /work/main
log() { echo "$(date +%T) $*" >> $D/eval.log; }
log start
G="--ranker oracle-exclusive --ranker oracle-mass --ranker silhouette --ranker pushability --ranker frontal --ranker nearest --ranker random"
M="--ranker model:models/sgdor-cpu-aisle --ranker model:$D/sgdor-cpu-push --ranker model:$D/sgdor-cpu-mass"
$B eval $D/gh120 --variant push --split val $G --out $D/ev-push-complete.csv >> $D/eval.log 2>&1; log ev-complete
$B eval $D/gh120 --variant push --split val --observation aisle-noisy $G $M --out $D/ev-push-aisle.csv >> $D/eval.log 2>&1; log ev-aisle
$B eval $D/gh120 --split val --observation aisle-noisy $G $M --out $D/ev-zbuf-aisle.csv >> $D/eval.log 2>&1; log ev-zbuf
P="--ranker oracle-exclusive --ranker oracle-mass --ranker silhouette --ranker pushability $M"
/usr/bin/time -f "%e s wall %U s user" $B push $H $P --observation aisle-noisy --queries 6 --local-physics --out $D/push-hogh >> $D/eval.log 2>&1; log push
log end
