#!/bin/bash
# Issue 18: push labels (hold, rapier-chain, local physics), 8 queries per scene, on the 120 training scenes.
B=/work/runs/sgdor-q
D=/work/runs/push18
log() { echo "$(date +%T) $*" >> $D/label.log; }
log start
/usr/bin/time -f "%e s wall %U s user" $B label $D/gh120 --variant push --queries 8 --local-physics >> $D/label.log 2>&1; log label
log end
