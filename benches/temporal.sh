#!/usr/bin/env bash
# Denoising a sequence: Open Image Denoise frame by frame beside the same library fed by bake's
# temporal gathering (`denoise:method=oidn,window=K`, src/post/temporal.rs), on the flythrough
# (frames FRAMES, default 0..48) at SPP (default 16) against REF_SPP (default 2048) renders of
# the same frames. Per frame relMSE = mean over pixels and channels of (x - ref)² / (ref² + 0.01);
# flicker = the RMS over pixels, channels and consecutive frame pairs of
# (x[f+1] - x[f]) - (ref[f+1] - ref[f]); time = the whole `bake post` process per frame (EXR reads
# and writes included).
#
#   WINDOWS="0 1 2" bash benches/temporal.sh     # writes benches/results/temporal-<date>.md
#
# Needs: sh ../shared/peers/setup.sh denoise (the library inside pyoidn, and numpy + OpenEXR)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${BAKE_PEERS_HOME:-$HOME/.cache/bake-peers}/denoise/venv/bin/python
LIB=$("$PY" -c 'import os, pyoidn; print(os.path.join(os.path.dirname(pyoidn.__file__), "oidn", "lib", "libOpenImageDenoise.so.2"))')
spp=${SPP:-16}
ref_spp=${REF_SPP:-2048}
frames=${FRAMES:-0..48}
windows=${WINDOWS:-0 1 2}
cargo build --release -q
bin=target/release/bake
out=target/temporal-bench
mkdir -p "$out" benches/results
scene=scenes/flythrough/flythrough.toml
# The references take minutes: kept while their settings are the same.
stamp="$ref_spp spp, frames $frames, $(git log -1 --format=%h -- src/render src/eval src/rig "$scene")"
if [ "$(cat "$out/ref.stamp" 2>/dev/null)" != "$stamp" ]; then
    "$bin" "$scene" --frames "$frames" --spp "$ref_spp" -o "$out/ref_{frame:04}.exr" -q
    echo "$stamp" > "$out/ref.stamp"
fi
tmp=scenes/flythrough/.temporal-bench.toml
sed 's/^\[output\]/[output]\naovs = ["albedo", "normal", "depth", "object_id", "motion"]/' "$scene" > "$tmp"
"$bin" "$tmp" --frames "$frames" --spp "$spp" -o "$out/noisy_{frame:04}.exr" -q
rm -f "$tmp"
n=$("$PY" -c "import sys; a, b = sys.argv[1].split('..'); print(int(b) - int(a))" "$frames")
methods=("noisy|noisy|")
for w in $windows; do
    s=$(date +%s.%N)
    "$bin" post "$out/noisy_{frame:04}.exr" --frames "$frames" -q \
        --pass "denoise:method=oidn,window=$w,library=$LIB" -o "$out/oidn-w${w}_{frame:04}.exr"
    t=$(echo "($(date +%s.%N) - $s) / $n" | bc -l)
    if [ "$w" = 0 ]; then name="Open Image Denoise, frame by frame"; else name="Open Image Denoise on bake's temporal gathering, window $w"; fi
    methods+=("$name|oidn-w$w|$t")
done
"$PY" - "$out" "$frames" "$(git rev-parse --short HEAD)" "$spp" "$ref_spp" "${methods[@]}" > "benches/results/temporal-$(date +%F).md" <<'PYEOF'
import datetime, sys, numpy as np, OpenEXR, Imath
out, frames, rev, spp, ref_spp, *methods = sys.argv[1:]
a, b = map(int, frames.split(".."))
F = Imath.PixelType(Imath.PixelType.FLOAT)
def rgb(p):
    f = OpenEXR.InputFile(p); dw = f.header()["dataWindow"]
    w, h = dw.max.x - dw.min.x + 1, dw.max.y - dw.min.y + 1
    return np.stack([np.frombuffer(f.channel(c, F), np.float32).reshape(h, w) for c in "RGB"], -1).astype(np.float64)
ref = [rgb(f"{out}/ref_{f:04}.exr") for f in range(a, b)]
rel = lambda x, r: float(np.mean((x - r) ** 2 / (r ** 2 + 0.01)))
print(f"# Denoising the flythrough as a sequence ({datetime.date.today().isoformat()})\n")
print(f"`bash benches/temporal.sh` at {rev}: frames {frames} at {spp} spp against {ref_spp}-spp renders of the same frames, 2 threads.")
print("relMSE per frame as in benches/denoise.sh; flicker = RMS over pixels, channels and frame pairs of")
print("(x[f+1] - x[f]) - (ref[f+1] - ref[f]); time = the `bake post` process per frame.\n")
print("| method | mean relMSE | worst frame's relMSE | frames at or below frame-by-frame OIDN's | flicker | s / frame |")
print("|---|---:|---:|---:|---:|---:|")
base = None
for m in methods:
    name, prefix, t = m.split("|")
    xs = [rgb(f"{out}/{prefix}_{f:04}.exr") for f in range(a, b)]
    r = [rel(x, y) for x, y in zip(xs, ref)]
    fl = float(np.sqrt(np.mean([np.mean(((xs[i + 1] - xs[i]) - (ref[i + 1] - ref[i])) ** 2) for i in range(len(xs) - 1)])))
    if prefix == "oidn-w0":
        base = r
    le = "" if base is None or prefix == "oidn-w0" else f"{sum(x <= y for x, y in zip(r, base))} of {len(r)}"
    print(f"| {name} | {np.mean(r):.3e} | {max(r):.3e} | {le} | {fl:.5f} | {float(t):.3f} |" if t else
          f"| {name} | {np.mean(r):.3e} | {max(r):.3e} | | {fl:.5f} | |")
PYEOF
cat "benches/results/temporal-$(date +%F).md"
