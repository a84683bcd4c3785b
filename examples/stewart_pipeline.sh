#!/usr/bin/env bash
# The Stewart stage: check the paper's wave case against the platform, turn it into leg
# positions (clamped where it leaves the stroke), recover poses from the legs by LM, and stream a
# short piece to the simulated platform over its pty, recording commanded and measured poses.
#   usage: examples/stewart_pipeline.sh [OUTDIR]
set -euo pipefail
out=${1:-out/examples}
mkdir -p "$out"

shiplift wave generate --spectrum jonswap --hs 4 --tp 8 --heading-deg 25 --duration 20 \
    -o "$out/deck.npz"
# which samples and legs leave the limits, by how much, and the largest scale that fits
shiplift stewart workspace --trajectory "$out/deck.npz" --plot "$out/workspace.png"
# without --clip this exits 2 naming the first sample, leg and margin
shiplift stewart ik "$out/deck.npz" --clip -o "$out/legs.mcap"
shiplift stewart fk "$out/legs.mcap" -o "$out/poses.npz"

shiplift wave generate --spectrum jonswap --hs 4 --tp 8 --heading-deg 25 --duration 2 \
    -o "$out/short.npz"
shiplift stewart play "$out/short.npz" --port sim --clip -o "$out/play.mcap"
