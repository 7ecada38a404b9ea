#!/usr/bin/env bash
# Loading a USD stage against loading the same model from glTF, in one run: Blender 5.3's
# USD exports of the shared glTF models (tests/data/usd/assets/blender) beside the glTF files
# they were exported from. `bake bench memory --json`'s `load_s` (parse, meshes, materials,
# textures decoded; not the world or the trees), each file's best of ROUNDS alternating rounds
# (the machine is shared: compare the ratios). Blender's .usdz export downscales textures
# (WaterBottle's four 2048² maps arrive as 512²), so that row is not like for like; the
# texture bytes column says so.
#
#   bash benches/usd-load.sh        # writes benches/results/usd-load-<date>.md
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
bin=$PWD/target/release/bake
rounds=${ROUNDS:-7}
table=benches/results/usd-load-$(date +%F).md
usd=tests/data/usd/assets/blender
pbr=../shared/assets/gltf-pbr
pairs=(
    "$usd/CesiumMan/CesiumMan.usdc tests/data/gltf/CesiumMan/CesiumMan.glb"
    "$usd/RiggedFigure/RiggedFigure.usda tests/data/gltf/RiggedFigure/RiggedFigure.glb"
    "$usd/RiggedSimple/RiggedSimple.usdc tests/data/gltf/RiggedSimple/RiggedSimple.glb"
    "$usd/BoxAnimated/BoxAnimated.usdc tests/data/gltf/BoxAnimated/BoxAnimated.gltf"
    "$usd/AnimatedMorphCube/AnimatedMorphCube.usdc tests/data/gltf/AnimatedMorphCube/AnimatedMorphCube.gltf"
    "$usd/WaterBottle/WaterBottle.usdz $pbr/WaterBottle/WaterBottle.gltf"
    "$usd/TextureTransformTest/TextureTransformTest.usdc $pbr/TextureTransformTest/TextureTransformTest.gltf"
    "$usd/EmissiveStrengthTest/EmissiveStrengthTest.usdc $pbr/EmissiveStrengthTest/EmissiveStrengthTest.glb"
)
load() { "$bin" bench memory --json "$1" 2>/dev/null | python3 -c "import json,sys; print(json.load(sys.stdin)['load_s'])"; }
tris() { "$bin" bench memory --json "$1" 2>/dev/null | python3 -c "import json,sys; d=json.load(sys.stdin); print(d['triangles'], round(d['texture_bytes'] / 2**20, 1))"; }
{
    echo "# USD against glTF loading, $(date +%F) at $(git rev-parse --short HEAD)"
    echo
    echo "\`bash benches/usd-load.sh\`: \`bake bench memory\`'s load time, best of $rounds alternating rounds, $(nproc) cores."
    echo
    echo "| model | USD file | triangles (USD / glTF) | texture MB (USD / glTF) | USD load ms | glTF load ms | USD / glTF |"
    echo "|---|---|---:|---:|---:|---:|---:|"
} >"$table"
for pair in "${pairs[@]}"; do
    read -r u g <<<"$pair"
    bu=1e9 bg=1e9
    for _ in $(seq "$rounds"); do
        bu=$(python3 -c "print(min($bu, $(load "$u")))")
        bg=$(python3 -c "print(min($bg, $(load "$g")))")
    done
    name=$(basename "$(dirname "$u")")
    read -r tu mu <<<"$(tris "$u")"
    read -r tg mg <<<"$(tris "$g")"
    python3 -c "print(f'| $name | $(basename "$u") | $tu / $tg | $mu / $mg | {$bu*1e3:.2f} | {$bg*1e3:.2f} | {$bu/$bg:.2f}x |')" >>"$table"
done
cat "$table"
