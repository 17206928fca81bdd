#!/usr/bin/env bash
# MuJoCo's C library for the side-by-side benchmark (issue 15; crates/plant/examples/mujoco.rs):
# the `mujoco-core` 4.0.0 wheel for CPython 3.11 / manylinux x86-64 from PyPI (its simple
# index, with curl; no Python), checked against its published SHA-256, unpacked into
# target/mujoco/. Apache-2.0 (MuJoCo's licence, target/mujoco/LICENSE after unpacking).
set -euo pipefail
cd "$(dirname "$0")/.."
out=target/mujoco
wheel=mujoco_core-4.0.0-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl
sha=885bd9b9cc0a6b5ba1114923eb954027652a6a0c115fa46b3218b83bae72ac4f
[ -f "$out/libmujoco.so.4.0.0" ] && { echo "$out/libmujoco.so.4.0.0"; exit 0; }
mkdir -p "$out"
url=$(curl -fsS https://pypi.org/simple/mujoco-core/ | grep -o "https://[^\"#]*/$wheel" | head -1)
[ -n "$url" ] || { echo "fetch-mujoco: $wheel not on PyPI's index" >&2; exit 1; }
curl -fsS -o "$out/$wheel" "$url"
echo "$sha  $out/$wheel" | sha256sum -c --quiet
unzip -q -o -j "$out/$wheel" mujoco/libmujoco.so.4.0.0 -d "$out"
unzip -q -o -j "$out/$wheel" 'mujoco_core-4.0.0.dist-info/*LICENSE*' -d "$out" 2>/dev/null || true
rm -f "$out/$wheel"
echo "$out/libmujoco.so.4.0.0"
