#!/bin/bash
# Issue 17: a far-field checkpoint trained on both aisles' observations of gh400.
set -euo pipefail
cd /work/runs/both17
S=./sgdor
GH400=/work/runs/push18b/gh400
log() { echo "$(date +%T) $*"; }
if [ ! -e obs400.done ]; then
  log observe gh400
  /usr/bin/time -v $S observe $GH400 --name aisle-both-noisy --views aisle-both --camera d405 --segmentation noisy > obs400.log 2>&1
  touch obs400.done
fi
if [ ! -e gh50.done ]; then
  log gen gh50
  [ -e gh50 ] || $S generate --preset greenhouse --scenes 50 --seed 2027 --val-fraction 1 --out gh50 > gen50.log 2>&1
  for spec in "aisle-both-noisy aisle-both noisy" "aisle-noisy aisle noisy" "aisle-both-gt aisle-both gt"; do
    set -- $spec
    log observe gh50 $1
    /usr/bin/time -v $S observe gh50 --name $1 --views $2 --camera d405 --segmentation $3 > obs50-$1.log 2>&1
  done
  touch gh50.done
fi
if [ ! -e train.done ]; then
  log train
  /usr/bin/time -v $S train $GH400 --preset cpu --observation aisle-both-noisy --far-field --out sgdor-cpu-aisle-both > train.log 2>&1
  touch train.done
fi
log done
