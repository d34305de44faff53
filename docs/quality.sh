#!/usr/bin/env bash
# Regenerates the tables of docs/QUALITY.md: every photo of testdata/, analysed with each
# configuration, rendered (seed 1) and compared with the photo. Prints one line per photo and
# configuration: name, configuration, `pistex compare --json`.
#
# Usage (from the repository root):
#   docs/quality.sh [SIZE [NAME=FLAGS ...]]
# SIZE is the render's edge in pixels [default: 2048], or 2x for twice the photo's width and
# height. Each NAME=FLAGS is a configuration: FLAGS are analysis flags of `pistex synth`, split
# at spaces [default: paper=--paper default=]. Examples:
#   docs/quality.sh                      # "The photos: paper vs defaults"
#   docs/quality.sh 2x iso='--isotropic --noise isotropic' cd='--isotropic --noise cook-derose' default=
# PISTEX=path/to/pistex uses that binary instead of building target/release/pistex.
# ORIGIN=X,Y renders at that origin (an unseen realisation: `analyze`, then `render --origin`)
# instead of `synth`'s frame, e.g. `ORIGIN=20000,-30000 docs/quality.sh 2x`.
set -euo pipefail
size=${1:-2048}
shift || true
configs=("$@")
[ ${#configs[@]} -eq 0 ] && configs=(paper=--paper default=)
if [ -z "${PISTEX:-}" ]; then
  cargo build --release -q -p pistex-cli
fi
bin=${PISTEX:-target/release/pistex}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for photo in testdata/*.png; do
  name=$(basename "$photo" .png)
  if [ "$size" = 2x ]; then
    # PNG header: width and height, big-endian, at bytes 16-23.
    read -r w0 w1 w2 w3 h0 h1 h2 h3 < <(od -An -tu1 -j16 -N8 "$photo")
    w=$(((w0 << 24) | (w1 << 16) | (w2 << 8) | w3))
    h=$(((h0 << 24) | (h1 << 16) | (h2 << 8) | h3))
    render_size=$((2 * w))x$((2 * h))
  else
    render_size=$size
  fi
  for config in "${configs[@]}"; do
    label=${config%%=*}
    read -r -a flags <<<"${config#*=}"
    if [ -n "${ORIGIN:-}" ]; then
      "$bin" analyze "$photo" -o "$tmp/$name.pistex.json" -q ${flags[@]+"${flags[@]}"}
      "$bin" render "$tmp/$name.pistex.json" -o "$tmp/$name.png" --size "$render_size" \
        --origin "$ORIGIN" -q
    else
      "$bin" synth "$photo" -o "$tmp/$name.png" --size "$render_size" -q ${flags[@]+"${flags[@]}"}
    fi
    printf '%s\t%s\t' "$name" "$label"
    "$bin" compare "$photo" "$tmp/$name.png" --json
  done
done
