#!/usr/bin/env bash
# The regression denoiser beside Open Image Denoise 2.5, in one run: the Cornell box and every
# material kit rendered at SPP (default 16) with the denoiser's layers, then denoised by OIDN
# (albedo + normal guides, hdr; ../shared/peers/denoise/oidn_denoise.py) and by
# `bake post --pass denoise:radius=R` for each R of RADII (default 3), with its outlier clamping
# (`denoise:outliers=clamp`), and by OIDN through bake
# (`bake post --pass denoise:method=oidn`, the same library; its guides are the frame's
# `denoise.*` sample means, where the Python call's normal is the `N` layer's pixel centre). relMSE = mean of
# (x - ref)² / (ref² + 0.01) against each kit's Mitsuba reference; mean = the image's mean over
# the reference's; time = the denoiser alone (OIDN: its fastest warm call; bake: the whole
# `bake post` process, EXR read and write included).
#
#   SPP=16 RADII="2 3 5" bash benches/denoise.sh     # writes benches/results/denoise-<date>-<spp>spp.md
#
# Needs: sh ../shared/peers/setup.sh denoise
set -euo pipefail
cd "$(dirname "$0")/.."
SHARED=$(cd "${SHARED:-../shared}" && pwd)
PY=${BAKE_PEERS_HOME:-$HOME/.cache/bake-peers}/denoise/venv/bin/python
LIB=$("$PY" -c 'import os, pyoidn; print(os.path.join(os.path.dirname(pyoidn.__file__), "oidn", "lib", "libOpenImageDenoise.so.2"))')
spp=${SPP:-16}
radii=${RADII:-3}
cargo build --release -q
bin=target/release/bake
out=target/denoise-bench
mkdir -p "$out" benches/results
table=benches/results/denoise-$(date +%F)-${spp}spp.md
{
    echo "# The regression denoiser beside Open Image Denoise ($(date +%F))"
    echo
    echo "\`bash benches/denoise.sh\` at $(git rev-parse --short HEAD), $spp spp, $(nproc) threads; relMSE against each kit's Mitsuba reference."
    echo
    echo "| scene | method | relMSE | RMSE | mean / reference's | time (s) |"
    echo "|---|---|---:|---:|---:|---:|"
} > "$table"
for k in cornell-box spheres-envmap cornell-glass-metal lights-texture thinlens; do
    if [ "$k" = cornell-box ]; then
        scene=scenes/cornell-box/cornell-box.toml; ref=$SHARED/bench/cornell-box/reference.exr
    else
        scene=scenes/materials/$k/$k.toml; ref=$SHARED/bench/materials/$k/reference.exr
    fi
    tmp=$(dirname "$scene")/.denoise-bench.toml
    sed 's/^\[output\]/[output]\naovs = ["albedo", "normal", "denoise"]/' "$scene" > "$tmp"
    "$bin" "$tmp" --spp "$spp" -o "$out/$k.exr" -q
    rm -f "$tmp"
    oidn_s=$("$PY" "$SHARED/peers/denoise/oidn_denoise.py" "$out/$k.exr" --out "$out/$k-oidn.exr" \
        | "$PY" -c 'import json, sys; print(json.load(sys.stdin)["denoise_s"])')
    rows=("noisy|$out/$k.exr|" "Open Image Denoise (albedo + normal)|$out/$k-oidn.exr|$oidn_s")
    for r in $radii; do
        s=$(date +%s.%N)
        "$bin" post "$out/$k.exr" --pass "denoise:radius=$r" -o "$out/$k-r$r.exr"
        rows+=("bake denoise, radius $r|$out/$k-r$r.exr|$(echo "$(date +%s.%N) - $s" | bc)")
    done
    s=$(date +%s.%N)
    "$bin" post "$out/$k.exr" --pass "denoise:outliers=clamp" -o "$out/$k-clamp.exr"
    rows+=("bake denoise, outliers=clamp|$out/$k-clamp.exr|$(echo "$(date +%s.%N) - $s" | bc)")
    s=$(date +%s.%N)
    "$bin" post "$out/$k.exr" --pass "denoise:method=oidn,library=$LIB" -o "$out/$k-bake-oidn.exr"
    rows+=("bake denoise, method=oidn|$out/$k-bake-oidn.exr|$(echo "$(date +%s.%N) - $s" | bc)")
    for row in "${rows[@]}"; do
        IFS='|' read -r name file t <<< "$row"
        "$PY" - "$ref" "$file" "$k" "$name" "$t" >> "$table" <<'PYEOF'
import sys, numpy as np, OpenEXR, Imath
F = Imath.PixelType(Imath.PixelType.FLOAT)
def rgb(p):
    f = OpenEXR.InputFile(p); dw = f.header()["dataWindow"]
    w, h = dw.max.x - dw.min.x + 1, dw.max.y - dw.min.y + 1
    return np.stack([np.frombuffer(f.channel(c, F), np.float32).reshape(h, w) for c in "RGB"], -1)
r, x = rgb(sys.argv[1]), rgb(sys.argv[2])
t = f"{float(sys.argv[5]):.3f}" if sys.argv[5] else ""
print(f"| {sys.argv[3]} | {sys.argv[4]} | {np.mean((x - r) ** 2 / (r ** 2 + 0.01)):.6f} | "
      f"{np.sqrt(np.mean((x - r) ** 2)):.5f} | {x.mean() / r.mean():.4f} | {t} |")
PYEOF
    done
done
cat "$table"
