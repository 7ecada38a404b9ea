#!/usr/bin/env bash
# Builds bake with profile-guided optimisation (PGO) into target/pgo/bake: an instrumented
# build renders a training set, llvm-profdata merges the counts, and the release build is
# compiled again with them, so LLVM lays out and inlines the path tracer's hot code by how it
# actually runs. Same results to the bit as `cargo build --release` (.ci/run checks it); 1.07-1.14x
# faster renders (docs/build.md). The training set leaves out the scenes bake is measured on
# (the Cornell box, the four material kits, the flythrough and the showreel).
#
#   bash scripts/pgo-build.sh            # then run target/pgo/bake
#
# Without llvm-profdata (rustup's llvm-tools component, installed here if rustup can), or with
# BAKE_PGO=off, it says so and builds a plain release binary into the same place. An up-to-date
# profile-guided binary is kept.
set -euo pipefail
cd "$(dirname "$0")/.."
out=target/pgo
mkdir -p "$out"

newer=$(find src Cargo.toml Cargo.lock scripts/pgo-build.sh scripts/pgo -newer "$out/bake" 2>/dev/null | head -1 || true)
if [ -x "$out/bake" ] && [ -f "$out/built-with-pgo" ] && [ -z "$newer" ]; then
    echo "pgo-build: $out/bake is up to date" >&2
    exit 0
fi

host=$(rustc -vV | sed -n 's/^host: //p')
profdata="$(rustc --print sysroot)/lib/rustlib/$host/bin/llvm-profdata"
if [ "${BAKE_PGO:-on}" != off ] && [ ! -x "$profdata" ] && command -v rustup >/dev/null 2>&1; then
    echo "pgo-build: installing rustup's llvm-tools component (for llvm-profdata)" >&2
    rustup component add llvm-tools >&2 || true
fi
if [ "${BAKE_PGO:-on}" = off ] || [ ! -x "$profdata" ]; then
    why="no llvm-profdata at $profdata"
    [ "${BAKE_PGO:-on}" = off ] && why="BAKE_PGO=off"
    echo "pgo-build: NOT profile-guided ($why): building a plain release binary" >&2
    cargo build --release --target-dir target
    rm -f "$out/built-with-pgo"
    cp target/release/bake "$out/bake"
    exit 0
fi

flags=${RUSTFLAGS:-}
prof="$PWD/$out/profiles"
rm -rf "$prof" "$out/train"
echo "pgo-build: 1/3 instrumented build" >&2
RUSTFLAGS="$flags -Cprofile-generate=$prof" cargo build --release --target-dir "$out/gen"

echo "pgo-build: 2/3 training renders" >&2
b="$out/gen/release/bake"
t="$out/train"
quiet() { "$@" > /dev/null; }
quiet "$b" scripts/pgo/train.toml -o "$t/train_{frame:04}.exr"
quiet "$b" bench render scripts/pgo/train.toml --spp 128 --adaptive 0.02 --adaptive-metric absolute
quiet "$b" bench render scripts/pgo/train.toml --spp 16 --adaptive 0.05 --adaptive-min-spp 4
quiet "$b" scenes/bunny/bunny.toml --spp 8 -o "$t/bunny_{frame:04}.png"
quiet "$b" scenes/showcase/water-bottle.toml --frames 0..2 --spp 8 --resolution 180x240 -o "$t/bottle_{frame:04}.png"
# The training scene through a thin lens (depth of field), its paths made absolute.
sed -e "s|\"\.\./\.\./|\"$PWD/|g" -e 's/^vfov = 40$/vfov = 40\naperture_radius = 0.06\nfocus_distance = 5.2/' \
    scripts/pgo/train.toml > "$t/train-lens.toml"
quiet "$b" "$t/train-lens.toml" --spp 8 --resolution 128x96 -o "$t/lens_{frame:04}.exr"
for s in dataset/dataset morph/morph skinning/dqs-vs-lbs ik-arm/ik-arm cesium-man/cesium-man; do
    quiet "$b" "scenes/$s.toml" --frames 0..3 --spp 8 -o "$t/$(basename "$s")_{frame:04}.png"
done
# Post passes and ICP too: code the training never runs is compiled as cold, and measured
# 5-15% slower than in the plain build.
quiet "$b" post "$t/train_0000.exr" -q --pass gaussian --pass bilateral -o "$t/post.exr"
# (a 1024² frame at 1 spp: the filters' loops over large images, grey and RGB)
quiet "$b" scenes/bunny/bunny.toml --spp 1 --resolution 1024x1024 -o "$t/big_{frame:04}.png"
quiet "$b" post "$t/big_0000.png" -q --pass gaussian --pass bilateral --pass harris-overlay --pass edges-overlay \
    -o "$t/big-post.png"
quiet "$b" post "$t/big_0000.png" -q --pass canny -o "$t/edges.png"
quiet "$b" post "$t/edges.png" -q --pass gaussian --pass bilateral --pass harris-overlay -o "$t/edges-post.png"
bunny=scenes/assets/stanford-bunny.obj.gz
quiet "$b" align "$bunny" "$bunny" --init 0.01,0.005,0,4,3,2
quiet "$b" align "$bunny" "$bunny" --init 0.01,0.005,0,4,3,2 --method point-to-plane --coarse-to-fine

echo "pgo-build: 3/3 optimised build" >&2
"$profdata" merge -o "$out/bake.profdata" "$prof"
# Functions the training never ran have no profile; that is expected, not a warning.
RUSTFLAGS="$flags -Cprofile-use=$PWD/$out/bake.profdata -Cllvm-args=-pgo-warn-missing-function=false" \
    cargo build --release --target-dir "$out/use"
cp "$out/use/release/bake" "$out/bake"
touch "$out/built-with-pgo"
echo "pgo-build: built $out/bake (profile-guided)" >&2
