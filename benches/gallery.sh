#!/usr/bin/env bash
# docs/gallery.md's images: each model of scenes/assets/gltf-pbr rendered by bake and by Blender
# Cycles (../shared/peers/blender/cycles_gltf_render.py, Blender's own glTF importer and
# Principled BSDF) at the same camera (Cycles' "frame" camera: the bounding box from the front
# and a little above, 40 degree field of view) and under the same HDRI (Blender's default
# equirectangular mapping, which is bake's with rotation = 90), 256 x 256, box filter.
#
#   sh ../shared/peers/setup.sh blender     # once
#   bash benches/gallery.sh [SPP]           # default 64
set -euo pipefail
cd "$(dirname "$0")/.."
spp=${1:-64}
peers=../shared/peers
py="$HOME/.cache/bake-peers/blender/venv/bin/python"
mpy="$HOME/.cache/bake-peers/render/venv/bin/python"
[ -x "$py" ] && [ -x "$mpy" ] || { echo "run: sh $peers/setup.sh render blender" >&2; exit 2; }
cargo build --release -q
out=docs/gallery
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
hdri=$PWD/scenes/assets/hdri/immenstadter_horn_1k.exr
for m in FlightHelmet/FlightHelmet.gltf WaterBottle/WaterBottle.gltf \
         MetalRoughSpheresNoTextures/MetalRoughSpheresNoTextures.glb NormalTangentTest/NormalTangentTest.glb \
         TextureTransformTest/TextureTransformTest.gltf EmissiveStrengthTest/EmissiveStrengthTest.glb; do
    name=$(basename "${m%.*}")
    model=$PWD/scenes/assets/gltf-pbr/$m
    "$py" $peers/blender/cycles_gltf_render.py "$model" --out "$tmp/$name-cycles.exr" --res 256 256 \
        --spp "$spp" --hdri "$hdri" --camera frame --filter box --threads 2 --json "$tmp/$name.json" >"$tmp/$name-cycles.log" 2>&1 \
        || { cat "$tmp/$name-cycles.log" >&2; exit 1; }
    # The camera Cycles used, back in glTF coordinates: (x, y, z)_blender -> (x, z, -y).
    read -r P T < <(python3 - "$tmp/$name.json" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
c = j.get("camera", j)
g = lambda v: "%.6f,%.6f,%.6f" % (v[0], v[2], -v[1])
print(g(c["position_blender"]), g(c["target_blender"]))
PY
)
    cat >"$tmp/$name.toml" <<TOML
[output]
path = "$tmp/$name-bake.exr"
resolution = [256, 256]
[render]
spp = $spp
max_depth = 8
[camera]
position = [$P]
look_at = [$T]
vfov = 40
[environment]
map = "$hdri"
rotation = 90
[[gltf]]
file = "$model"
TOML
    s=$(date +%s.%N)
    target/release/bake "$tmp/$name.toml" -q
    e=$(date +%s.%N)
    # Both EXRs to PNG the same way: clamp, sRGB (Mitsuba's Bitmap, from the render peer).
    "$mpy" -c "import mitsuba as mi, sys; mi.set_variant('scalar_rgb')
for a, b in zip(sys.argv[1::2], sys.argv[2::2]):
    mi.Bitmap(a).convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, True).write(b)" \
        "$tmp/$name-bake.exr" "$out/$name-bake.png" "$tmp/$name-cycles.exr" "$out/$name-cycles.png"
    cyc=$(grep -o 'render_s=[0-9.]*' "$tmp/$name-cycles.log" | head -1 | cut -d= -f2)
    printf '%s: bake %.2f s (load included), Cycles render %s s\n' "$name" "$(echo "$e - $s" | bc)" "$cyc"
done
