#!/usr/bin/env bash
# Loading a USD stage against loading the same model from glTF, in one run: Blender 5.3's
# USD exports of the shared glTF models (tests/data/usd/assets/blender) beside the glTF files
# they were exported from, all loaded by one `bake bench load` process (parse, meshes,
# materials, textures decoded; not the world or the trees), ROUNDS rounds with the files in
# turn: the first load of each (what a one-off `bake FILE` pays) and the best of all (the
# steady state). The machine is shared: compare the ratios. Blender's .usdz export downscales textures
# (WaterBottle's four 2048² maps arrive as 512²), so that row is not like for like; the
# texture bytes column says so.
#
#   bash benches/usd-load.sh        # writes benches/results/usd-load-<date>.md
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
bin=$PWD/target/release/bake
rounds=${ROUNDS:-50}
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
tris() { "$bin" bench memory --json "$1" 2>/dev/null | python3 -c "import json,sys; d=json.load(sys.stdin); print(d['triangles'], round(d['texture_bytes'] / 2**20, 1))"; }
files=()
for pair in "${pairs[@]}"; do
    read -r u g <<<"$pair"
    files+=("$u" "$g")
done
report=$(mktemp)
# One unmeasured load of everything first: the process's own start-up (thread pool, page
# faults on the binary) is not the first file's.
"$bin" bench load --rounds 1 "${files[@]}" >/dev/null
"$bin" bench load --rounds "$rounds" --json "${files[@]}" >"$report"
# Pixar's usd-core on the same USD files, when installed (sh ../shared/peers/setup.sh usd).
peer_py=${BAKE_PEERS_HOME:-$HOME/.cache/bake-peers}/usd/venv/bin/python
peer=$(mktemp)
trap 'rm -f "$report" "$peer"' EXIT
if [ -x "$peer_py" ]; then
    usd_files=()
    for pair in "${pairs[@]}"; do read -r u _ <<<"$pair"; usd_files+=("$u"); done
    "$peer_py" benches/usd_core_load.py "$rounds" "${usd_files[@]}" >"$peer"
    peer_note="usd-core $("$peer_py" -c 'from pxr import Usd; print(".".join(map(str, Usd.GetVersion())))')"
else
    echo '{}' >"$peer"
    peer_note="usd-core not installed (sh ../shared/peers/setup.sh usd): its columns are empty"
fi
{
    echo "# USD against glTF loading, $(date +%F) at $(git rev-parse --short HEAD)"
    echo
    echo "\`bash benches/usd-load.sh\`: one \`bake bench load --rounds $rounds\` over all files in turn, $(nproc) cores; ms."
    echo "bake's load is the whole scene (parse, compose, meshes, materials, textures decoded). Beside it,"
    echo "$peer_note in the same run, best of $rounds: \`Usd.Stage.Open\` alone, and open + every"
    echo "attribute and relationship read (benches/usd_core_load.py; through Python; no meshes built, no textures)."
    echo
    echo "| model | USD file | triangles (USD / glTF) | texture MB (USD / glTF) | USD first | glTF first | first ratio | USD best | glTF best | best ratio | usd-core open | usd-core open + read all |"
    echo "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
} >"$table"
for pair in "${pairs[@]}"; do
    read -r u g <<<"$pair"
    name=$(basename "$(dirname "$u")")
    read -r tu mu <<<"$(tris "$u")"
    read -r tg mg <<<"$(tris "$g")"
    python3 - "$report" "$peer" "$u" "$g" "$name" "$tu / $tg" "$mu / $mg" >>"$table" <<'PY'
import json, os, sys
report, peer, u, g, name, tris, mb = sys.argv[1:]
by = {s["scene"]: s for s in json.load(open(report))["scenes"]}
p = json.load(open(peer)).get(u)
a, b = by[u], by[g]
pc = f"{p['open_best_s']*1e3:.3f} | {p['read_all_best_s']*1e3:.3f}" if p else " | "
print(f"| {name} | {os.path.basename(u)} | {tris} | {mb} | {a['first_s']*1e3:.2f} | {b['first_s']*1e3:.2f} | "
      f"{a['first_s']/b['first_s']:.2f}x | {a['best_s']*1e3:.3f} | {b['best_s']*1e3:.3f} | {a['best_s']/b['best_s']:.2f}x | {pc} |")
PY
done
cat "$table"
