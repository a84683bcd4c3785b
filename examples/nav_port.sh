#!/usr/bin/env bash
# Navigation in the scaled port: list its named areas, plan home -> pick-up area on the inflated
# costmap, then simulate the UiAbot driving from the pick-up area to the shore around a drum
# that is not on the map (paper Fig. 16 i-j), recorded for Foxglove.
#   usage: examples/nav_port.sh [OUTDIR]
set -euo pipefail
out=${1:-out/examples}
mkdir -p "$out"

shiplift nav map port -o "$out/port.png"
shiplift nav plan port --start 7.0 4.8 --goal 1.0 4.3 --goal-yaw-deg 90 -o "$out/plan.npz"
shiplift nav drive port --start 1.0 4.3 --start-yaw-deg 90 --goal 6.8 2.0 --goal-yaw-deg -90 \
    --obstacle 6.35,3.45,0.2 --seed 0 -o "$out/drive.mcap"
shiplift nav drive port --start 1.0 4.3 --start-yaw-deg 90 --goal 6.8 2.0 --goal-yaw-deg -90 \
    --obstacle 6.35,3.45,0.2 --seed 0 -o "$out/drive.png"
