#!/usr/bin/env bash
# Regenerates the tables of docs/QUALITY.md: every photo of testdata/, analysed with the paper's
# configuration and with the defaults, rendered at 2048² (seed 1) and compared with the photo.
# Usage: docs/quality.sh [SIZE]   (from the repository root; about 5 minutes on 2 cores)
set -euo pipefail
size=${1:-2048}
cargo build --release -q -p pistex-cli
bin=target/release/pistex
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for photo in testdata/*.png; do
  name=$(basename "$photo" .png)
  for config in paper default; do
    flags=()
    [ "$config" = paper ] && flags=(--paper)
    "$bin" synth "$photo" -o "$tmp/$name.png" --size "$size" -q "${flags[@]}"
    printf '%s\t%s\t' "$name" "$config"
    "$bin" compare "$photo" "$tmp/$name.png" --json
  done
done
