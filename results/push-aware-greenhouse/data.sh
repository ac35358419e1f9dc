#!/bin/bash
# Issue 18: a greenhouse training set for the push-trained checkpoint (seed 31, not used for tuning), observed as the aisle checkpoint's.
B=/work/runs/sgdor-fixa
D=/work/runs/push18
log() { echo "$(date +%T) $*" >> $D/data.log; }
log start
/usr/bin/time -f "%e s wall %U s user" $B generate --preset greenhouse --scenes 120 --seed 31 --val-fraction 0.15 --out $D/gh120 >> $D/data.log 2>&1; log gen
/usr/bin/time -f "%e s wall %U s user" $B observe $D/gh120 --name aisle-noisy --views aisle --camera d405 --segmentation noisy >> $D/data.log 2>&1; log obs
log end
