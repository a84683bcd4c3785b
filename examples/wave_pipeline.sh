#!/usr/bin/env bash
# The wave stage as a shell pipeline: generate deck motion to stdout (an unindexed MCAP stream),
# measure it from stdin, and keep a CSV copy for a spreadsheet.
#   usage: examples/wave_pipeline.sh [OUTDIR]
set -euo pipefail
out=${1:-out/examples}
mkdir -p "$out"

# the paper's case: JONSWAP Hs 4 m, Tp 8 s, waves 25 deg off the bow, translations x 1e-2
shiplift wave generate --spectrum jonswap --hs 4 --tp 8 --heading-deg 25 --duration 300 \
    --seed 1 -o - | tee "$out/deck.mcap" | shiplift wave stats - --plot "$out/deck_spectrum.png"

shiplift wave generate --hs 4 --tp 8 --duration 10 --rate 50 -o "$out/deck.csv"
head -3 "$out/deck.csv"
