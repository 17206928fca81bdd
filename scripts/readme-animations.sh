#!/usr/bin/env bash
# Renders the README's animations from the committed gaits (run it again after re-optimizing
# and re-committing models/gh2010-h0918v3.par or models/study/*-two-step.par):
#   scripts/readme-animations.sh
# Writes docs/media/{gh2010-reflex,tlu-two-step,ubg-two-step}.gif and ubg-vs-tlu.svg: 6 s of
# steady walking (12-18 s, after the reflex-to-CPG switch, 5.5-9 s), 20 fps.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --bin cpg-walk
bin=target/release/cpg-walk
out=docs/media
mkdir -p "$out"
common=(--from 12 --to 18 --fps 20)
"$bin" render models/gh2010-h0918v3.par --scenario models/gh2010-h0918v3.scone "${common[@]}" --out "$out/gh2010-reflex.gif"
"$bin" render models/study/tlu-two-step.par --scenario models/study/tlu-full.scone "${common[@]}" --out "$out/tlu-two-step.gif"
"$bin" render models/study/ubg-two-step.par --scenario models/study/ubg-full.scone "${common[@]}" --out "$out/ubg-two-step.gif"
"$bin" render models/study/ubg-two-step.par --scenario models/study/ubg-full.scone \
  --compare models/study/tlu-two-step.par --compare-scenario models/study/tlu-full.scone \
  --width 400 --height 300 "${common[@]}" --out "$out/ubg-vs-tlu.svg"
ls -l "$out"
