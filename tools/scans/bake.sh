#!/usr/bin/env bash
# Rebuilds assets/scans/: four clothed, rigged CC0 characters (Quaternius's modular men and women,
# as copied in trebeljahr/quaternius-showcase) posed with their own skeleton and baked into static
# meshes by examples/bake_character.rs. Usage: tools/scans/bake.sh QUATERNIUS_SHOWCASE_CHECKOUT
# (a work tree at commit eab2e43a7e688dad1cc6be764c1c4ba593e1961c, or its git directory).
set -euo pipefail
src=${1:?usage: tools/scans/bake.sh QUATERNIUS_SHOWCASE_CHECKOUT}
commit=eab2e43a7e688dad1cc6be764c1c4ba593e1961c
cd "$(dirname "$0")/../.."
cargo build --release --example bake_character
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# source file, pose, output
while read -r file pose out; do
  git -C "$src" show "$commit:public/glb/$file" >"$tmp/in.glb"
  target/release/examples/bake_character "$tmp/in.glb" "$pose" "assets/scans/$out"
done <<'LIST'
modular_men/Casual.glb sit casual_man_sitting.glb
modular_women/Formal.glb sit formal_woman_sitting.glb
modular_women/Casual.glb lie casual_woman_lying.glb
modular_men/Suit.glb stand suit_man_standing.glb
LIST
