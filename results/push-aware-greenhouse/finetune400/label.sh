#!/bin/bash
# Issue 18 next step: push labels (hold, rapier-chain, local physics, 8 queries per scene) on the
# aisle checkpoint's own training set gh400 (greenhouse, seed 0, 360/40), observed aisle-noisy.
# Resumable: rerun this script and `label` skips every scene already labelled.
B=/work/runs/push18b/sgdor; D=/work/runs/push18b
log() { echo "$(date +%T) $*" >> $D/run.log; }
log start
[ -f $D/gh400/manifest.json ] || { /usr/bin/time -f "%e s wall %U s user" $B generate --preset greenhouse --scenes 400 --seed 0 --val-fraction 0.1 --out $D/gh400 >> $D/gen.log 2>&1; log gen $?; }
[ -f $D/obs.done ] || { /usr/bin/time -f "%e s wall %U s user" $B observe $D/gh400 --name aisle-noisy --views aisle --camera d405 --segmentation noisy >> $D/obs.log 2>&1 && touch $D/obs.done; log obs $?; }
/usr/bin/time -f "%e s wall %U s user" $B label $D/gh400 --variant push --queries 8 --local-physics >> $D/label.log 2>&1; log label $?
log end
