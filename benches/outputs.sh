#!/usr/bin/env bash
# Renders a fixed set of outputs with one bake binary and lists their SHA-256, so that two
# builds can be compared byte for byte (a refactor must not change a single output):
#
#   bash benches/outputs.sh OUT_DIR [BAKE_BINARY]      # default binary: target/release/bake
#   diff <(cd A && sha256sum *) <(cd B && sha256sum *)  # or: diff A/SHA256SUMS B/SHA256SUMS
#
# The set: every golden image's command (golden/README.md), the furnace scenes of
# tests/furnace.rs (EXR), the Cornell box at its full 256x256 256 spp (EXR), and a few paths
# the goldens do not cover (independent sampler, area light sampling, the denoiser's guide
# buffers through a joint-bilateral [[post]], 16-bit PNG, half EXR, a glTF default scene with
# its sun and base-colour texture).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
out=$(mkdir -p "$1" && cd "$1" && pwd)
bake=$(cd "$(dirname "${2:-target/release/bake}")" && pwd)/$(basename "${2:-target/release/bake}")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
b() { "$bake" "$@" -q; }

# Golden commands.
b "$root/scenes/cornell-box/cornell-box.toml" --spp 16 --resolution 64x64 -o "$out/cornell-box-64-16spp.png"
b "$root/scenes/bunny/bunny.toml" --spp 16 --resolution 128x72 -o "$out/bunny-128x72-16spp.png"
b "$root/scenes/flythrough/flythrough.toml" --spp 16 --resolution 128x72 --frames 0,24,47 -o "$out/flythrough-{frame}.png"
b "$root/scenes/cesium-man/cesium-man.toml" --spp 16 --resolution 96x72 --frames 0,30 -o "$out/cesium-man-{frame}.png"
b "$root/scenes/morph/morph.toml" --spp 16 --resolution 128x72 --frames 12,40 -o "$out/morph-{frame}.png"
b "$root/scenes/ik-arm/ik-arm.toml" --spp 16 --resolution 128x72 --frames 12,36 -o "$out/ik-arm-{frame}.png"
b "$root/scenes/skinning/dqs-vs-lbs.toml" --spp 16 --resolution 128x72 --frames 36 -o "$out/dqs-vs-lbs-{frame}.png"
b "$root/scenes/cornell-box/cornell-box.toml" --spp 16 --resolution 128x128 -o "$out/cornell-128.exr"
"$bake" post "$out/cornell-128.exr" --pass gaussian:sigma=1 --pass harris-overlay:block=3,k=0.04,threshold=0.01 -o "$out/cornell-harris.png" -q
"$bake" post "$out/cornell-128.exr" --pass edges-overlay:low=20,high=60 -o "$out/cornell-edges.png" -q

# The Cornell box as the Mitsuba reference test renders it.
b "$root/scenes/cornell-box/cornell-box.toml" -o "$out/cornell-256-256spp.exr"

# Furnaces (tests/furnace.rs).
furnace() { # albedo sampler smooth
    cat > s.toml <<EOF
[output]
path = "f.exr"
resolution = [32, 32]
[render]
spp = 16
max_depth = -1
sampler = "$2"
[camera]
position = [0, 0, 3]
look_at = [0, 0, 0]
vfov = 45
[environment]
radiance = [1, 1, 1]
[[material]]
name = "m"
albedo = [$1, $1, $1]
[[mesh]]
shape = "sphere"
subdivisions = 3
material = "m"
smooth = $3
EOF
    b s.toml -o "$out/furnace-sphere-$1-$2-$3.exr"
}
furnace 1.0 sobol false
furnace 1.0 independent false
furnace 0.8 sobol false
furnace 1.0 sobol true
emitting() { # max_depth light_sampling sampler
    cat > e.toml <<EOF
[output]
path = "f.exr"
resolution = [24, 24]
[render]
spp = 64
max_depth = $1
light_sampling = "$2"
sampler = "$3"
[camera]
position = [0.1, -0.2, 0.3]
look_at = [1, 0.5, 0]
vfov = 90
[[material]]
name = "glow"
albedo = [0.5, 0.5, 0.5]
emission = [1, 1, 1]
[[mesh]]
shape = "sphere"
subdivisions = 2
material = "glow"
flip_normals = true
EOF
    b e.toml -o "$out/furnace-emitting-$1-$2-$3.exr"
}
emitting -1 power sobol
emitting -1 area independent
emitting 1 power sobol
emitting 2 power sobol
emitting 3 power sobol

# Paths the goldens do not reach.
sed -e 's/^\[render\]/[render]\nsampler = "independent"\nlight_sampling = "area"/' "$root/scenes/cornell-box/cornell-box.toml" > "$root/scenes/cornell-box/.outputs-indep.toml"
trap 'rm -rf "$work" "$root/scenes/cornell-box/.outputs-indep.toml"' EXIT
b "$root/scenes/cornell-box/.outputs-indep.toml" --spp 16 --resolution 64x64 -o "$out/cornell-independent-area.exr"
cat "$root/scenes/cornell-box/cornell-box.toml" > "$root/scenes/cornell-box/.outputs-indep.toml"
cat >> "$root/scenes/cornell-box/.outputs-indep.toml" <<'EOF'
[[post]]
pass = "joint-bilateral"
d = 7
sigma_color = 0.05
sigma_space = 2
sigma_value = 0.5
EOF
b "$root/scenes/cornell-box/.outputs-indep.toml" --spp 8 --resolution 64x64 -o "$out/cornell-denoised.exr"
cat > hdr.toml <<'EOF'
[output]
path = "o/x.png"
formats = ["png", "exr"]
png_depth = 16
exr_precision = "f16"
resolution = [16, 8]
[camera]
position = [0, 0, 5]
look_at = [0, 0, 0]
[environment]
radiance = [0.25, 0.5, 1.0]
sun_direction = [0.3, 1, 0.2]
sun_irradiance = [2, 2, 2]
[[material]]
name = "m"
[[mesh]]
shape = "cube"
material = "m"
EOF
b hdr.toml
cp o/x.png "$out/png16.png"
cp o/x.exr "$out/exr-half.exr"
b "$root/scenes/assets/gltf/CesiumMan/CesiumMan.glb" --spp 4 --resolution 64x48 --frames 10 -o "$out/cesium-default-scene-{frame}.png"

cd "$out" && sha256sum -- *.png *.exr > SHA256SUMS
echo "$(wc -l < SHA256SUMS) outputs hashed in $out/SHA256SUMS"
