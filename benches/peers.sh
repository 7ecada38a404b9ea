#!/usr/bin/env bash
# Side-by-side measurements of bake against its peers, in one run on one machine (the machine
# is shared and noisy: only the ratios in one run mean anything).
#
#   bash benches/peers.sh rays      # bake bench rays vs Embree 4.4 (single thread)
#   bash benches/peers.sh cbox      # Cornell box time-to-RMSE vs Mitsuba 3 llvm_ad_rgb, every sampler of both,
#                                   # then ROUNDS (default 5) paired rounds of the two criteria
#   bash benches/peers.sh kits      # the same for the material kits lights-texture and cornell-glass-metal
#   bash benches/peers.sh envmap    # the same for spheres-envmap: masked RMSE, RMS over four seeds
#   bash benches/peers.sh align     # ICP + kd-tree vs Open3D 0.20 and SciPy cKDTree (bunny and 1M points)
#   bash benches/peers.sh speed     # samples/s at 64 spp, 2 threads, against Mitsuba 3 llvm_ad_rgb independent on
#                                   # the Cornell box and every material kit: ROUNDS (default 5) paired rounds;
#                                   # writes benches/results/speed-<date>.md
#
# Dr.Jit compiles Mitsuba's kernels on first use and caches them (~/.drjit): every Mitsuba
# configuration is run once unmeasured (`warm`) before it is timed, so its times are its
# steady state, as for every frame after a user's first.
#
# Needs the project's shared peer scripts beside the repo (../shared/peers; set SHARED=...) with
# their environments set up: sh ../shared/peers/setup.sh render
set -euo pipefail
cd "$(dirname "$0")/.."
SHARED=$(cd "${SHARED:-../shared}" && pwd)
run="sh $SHARED/peers/run"
out=target/peers
mkdir -p "$out"
# bake's best build, as Mitsuba's best variant: the profile-guided one (docs/build.md), which
# renders the plain build's bits 1.07-1.14x faster. BAKE_BIN=target/release/bake measures the plain one.
if [ -z "${BAKE_BIN:-}" ]; then
    bash scripts/pgo-build.sh
fi
bake=${BAKE_BIN:-target/pgo/bake}
echo "== bake binary: $bake"

# One unmeasured Mitsuba run of a configuration (its kernels compiled and cached).
warm() {
    (cd "$out" && $run render mitsuba_cbox.py --variant llvm_ad_rgb --threads 2 "$@" > /dev/null 2>&1) || true
}

case "${1:-all}" in
rays | all)
    echo "== rays: load $(cut -d' ' -f1-3 /proc/loadavg)"
    (cd "$out" && $run render embree_rays.py --threads 1 --json embree-t1.json >/dev/null)
    $bake bench rays --threads 1 --json > "$out/bake-rays-bunny.json"
    $bake bench rays --threads 1 --subdivide 2 --json > "$out/bake-rays-bunny1m.json"
    echo "== load after: $(cut -d' ' -f1-3 /proc/loadavg)"
    python3 - "$out" <<'PY'
import json, sys
d = sys.argv[1]
e = {r["mesh"]: r for r in json.load(open(f"{d}/embree-t1.json"))["results"]}
for mesh, f in [("bunny", "bake-rays-bunny.json"), ("bunny-1m", "bake-rays-bunny1m.json")]:
    b = json.load(open(f"{d}/{f}")); r = e[mesh]
    print(f"{mesh:9} build s: bake {b['build_s']:.3f} embree {r['commit_s']:.3f} | "
          f"primary Mrays/s: bake {b['primary_mrays_s']:.2f} embree {r['primary']['mrays_per_s']:.2f} "
          f"ratio {b['primary_mrays_s']/r['primary']['mrays_per_s']:.2f} | "
          f"incoherent: bake {b['incoherent_mrays_s']:.2f} embree {r['incoherent']['mrays_per_s']:.2f} "
          f"ratio {b['incoherent_mrays_s']/r['incoherent']['mrays_per_s']:.2f} | "
          f"hits {b['primary_hits']}/{b['incoherent_hits']} vs {r['primary']['hits']}/{r['incoherent']['hits']}")
PY
    ;;&
cbox | all)
    # Mitsuba 3 at its best configuration (llvm_ad_rgb, 2 threads) with each of its samplers,
    # orthogonal at squares of primes (it rounds spp up to one), then bake with each of its
    # samplers; the summary gives the lowest Mitsuba RMSE at 64 spp among independent,
    # multijitter and ldsampler, the fastest Mitsuba render that reaches it, and bake's.
    echo "== cbox: load $(cut -d' ' -f1-3 /proc/loadavg)"
    ref=$PWD/tests/data/reference.exr
    : > "$out/mitsuba-cbox.jsonl"
    for s in independent multijitter ldsampler orthogonal; do
        warm --sampler $s --spp 16 --ref "$ref"
    done
    for s in independent multijitter ldsampler; do
        for spp in 16 64 128; do
            (cd "$out" && $run render mitsuba_cbox.py --variant llvm_ad_rgb --threads 2 --sampler $s --spp $spp \
                --ref "$ref" 2>/dev/null | tail -1 | sed "s/^[^{]*{/{\"sampler\": \"$s\", /" >> mitsuba-cbox.jsonl)
        done
    done
    for spp in 25 49 121 169; do
        (cd "$out" && $run render mitsuba_cbox.py --variant llvm_ad_rgb --threads 2 --sampler orthogonal --spp $spp \
            --ref "$ref" 2>/dev/null | tail -1 | sed "s/^[^{]*{/{\"sampler\": \"orthogonal\", /" >> mitsuba-cbox.jsonl)
    done
    for s in sobol zsobol pmj02 independent; do
        $bake bench render scenes/cornell-box/cornell-box.toml --threads 2 --sampler $s --spp 16,32,48,64,96,128 \
            --reference "$ref" --json > "$out/bake-cbox-$s.json"
    done
    # Adaptive sampling (Cycles' noise threshold; first check at 16 spp, at most 1024), and
    # with the error in linear radiance (first check at 32).
    for t in 0.05 0.02 0.015 0.01; do
        $bake bench render scenes/cornell-box/cornell-box.toml --threads 2 --spp 1024 --adaptive $t \
            --adaptive-min-spp 16 --reference "$ref" --json > "$out/bake-cbox-adaptive-$t.json"
    done
    for t in 0.008 0.011 0.014; do
        $bake bench render scenes/cornell-box/cornell-box.toml --threads 2 --spp 1024 --adaptive $t \
            --adaptive-min-spp 32 --adaptive-metric absolute --reference "$ref" --json \
            > "$out/bake-cbox-adaptive-absolute-$t.json"
    done
    # At most 256 spp: the light's edge, which reaches any cap, gets fewer (docs/sampling.md).
    for t in 0.010 0.011; do
        $bake bench render scenes/cornell-box/cornell-box.toml --threads 2 --spp 256 --adaptive $t \
            --adaptive-min-spp 32 --adaptive-metric absolute --reference "$ref" --json \
            > "$out/bake-cbox-adaptive-absolute-cap256-$t.json"
    done
    echo "== load after: $(cut -d' ' -f1-3 /proc/loadavg)"
    python3 - "$out" <<'PY'
import glob, json, sys
d = sys.argv[1]
# (a line may start with a terminal colour reset that Mitsuba's logger printed)
m = [json.loads(l[l.index("{"):]) for l in open(f"{d}/mitsuba-cbox.jsonl") if "{" in l]
print("renderer, sampler    spp   render s   RMSE     Msamples/s")
for r in m:
    print(f"mitsuba {r['sampler']:12} {r['spp']:4} {r['render_s']:8.3f}  {r['rmse']:.5f}  {r['width']*r['height']*r['spp']/r['render_s']/1e6:6.2f}")
bake = {}
for s in ["sobol", "zsobol", "pmj02", "independent"]:
    b = json.load(open(f"{d}/bake-cbox-{s}.json")); bake[s] = b["runs"]
    for r in b["runs"]:
        print(f"bake    {s:12} {r['spp']:4} {r['wall_s']:8.3f}  {r['rmse']:.5f}  {r['samples_per_s']/1e6:6.2f}")
bake["sobol, adaptive"] = []
for t in ["0.05", "0.02", "0.015", "0.01"]:
    r = json.load(open(f"{d}/bake-cbox-adaptive-{t}.json"))["runs"][0]
    bake["sobol, adaptive"].append(r)
    print(f"bake    adaptive {t:6} mean {r['mean_spp']:6.1f} spp {r['wall_s']:8.3f}  {r['rmse']:.5f}  {r['samples_per_s']/1e6:6.2f}")
bake["sobol, adaptive absolute"] = []
for t in ["0.008", "0.011", "0.014"]:
    r = json.load(open(f"{d}/bake-cbox-adaptive-absolute-{t}.json"))["runs"][0]
    bake["sobol, adaptive absolute"].append(r)
    print(f"bake    absolute {t:6} mean {r['mean_spp']:6.1f} spp {r['wall_s']:8.3f}  {r['rmse']:.5f}  {r['samples_per_s']/1e6:6.2f}")
bake["sobol, adaptive absolute, at most 256"] = []
for f in sorted(glob.glob(f"{d}/bake-cbox-adaptive-absolute-cap256-*.json")):
    t = f.rsplit("-", 1)[1][: -len(".json")]
    r = json.load(open(f))["runs"][0]
    bake["sobol, adaptive absolute, at most 256"].append(r)
    print(f"bake    abs ≤256 {t:6} mean {r['mean_spp']:6.1f} spp {r['wall_s']:8.3f}  {r['rmse']:.5f}  {r['samples_per_s']/1e6:6.2f}")
target = min(r["rmse"] for r in m if r["spp"] == 64 and r["sampler"] != "orthogonal")
reach = [r for r in m if r["rmse"] <= target]
fast = min(reach, key=lambda r: r["render_s"])
print(f"target: Mitsuba's lowest 64-spp RMSE {target:.5f}; fastest Mitsuba render reaching it: "
      f"{fast['sampler']} {fast['spp']} spp in {fast['render_s']:.3f} s")
for s, runs in bake.items():
    ok = [r for r in runs if r["rmse"] <= target]
    if ok:
        r = min(ok, key=lambda r: r["wall_s"])
        print(f"bake {s}: {r['mean_spp']:.1f} spp in {r['wall_s']:.3f} s = {r['wall_s']/fast['render_s']:.2f}x Mitsuba's time")
    else:
        print(f"bake {s}: does not reach it at the spp run")
ind = [r for r in m if r["sampler"] == "independent" and r["spp"] == 64][0]
bs = [r for r in bake["sobol"] if r["spp"] == 64][0]
print(f"samples/s at 64 spp: bake sobol {bs['samples_per_s']/1e6:.2f} M, Mitsuba independent "
      f"{ind['width']*ind['height']*64/ind['render_s']/1e6:.2f} M")
PY
    # The two criteria again as paired rounds (the machine is noisy, and one run of each
    # renderer is one sample of that noise): per round, Mitsuba independent 64 spp then bake
    # sobol 64 spp (samples/s), and Mitsuba multijitter 64 spp then bake's adaptive render
    # (absolute 0.011, at most 256: time to Mitsuba's 64-spp error); the median of the
    # per-round ratios and their range. ROUNDS=0 skips them.
    rounds=${ROUNDS:-5}
    : > "$out/paired-cbox.jsonl"
    for r in $(seq "$rounds"); do
        for s in independent multijitter; do
            (cd "$out" && $run render mitsuba_cbox.py --variant llvm_ad_rgb --threads 2 --sampler $s --spp 64 \
                --ref "$ref" 2>/dev/null | tail -1 | sed "s/^[^{]*{/{\"who\": \"mitsuba\", \"sampler\": \"$s\", /" \
                >> paired-cbox.jsonl)
            if [ $s = independent ]; then
                args="--spp 64"
            else
                args="--spp 256 --adaptive 0.011 --adaptive-min-spp 32 --adaptive-metric absolute"
            fi
            $bake bench render scenes/cornell-box/cornell-box.toml --threads 2 $args --reference "$ref" --json \
                | python3 -c "import json,sys; r=json.load(sys.stdin)['runs'][0]; r['who']='bake'; print(json.dumps(r))" \
                >> "$out/paired-cbox.jsonl"
        done
    done
    echo "== load after the rounds: $(cut -d' ' -f1-3 /proc/loadavg)"
    python3 - "$out" "$rounds" <<'PY'
import json, statistics, sys
d, n = sys.argv[1], int(sys.argv[2])
if n == 0:
    sys.exit()
rows = [json.loads(l[l.index("{"):]) for l in open(f"{d}/paired-cbox.jsonl") if "{" in l]
sps, time, rmse = [], [], []
for k in range(0, len(rows) - 3, 4):
    mi, bs, mm, ba = rows[k : k + 4]
    m_sps = mi["width"] * mi["height"] * 64 / mi["render_s"]
    sps.append(bs["samples_per_s"] / m_sps)
    time.append(ba["wall_s"] / mm["render_s"])
    rmse.append((ba["rmse"], mm["rmse"]))
    print(f"round {k // 4 + 1}: samples/s bake {bs['samples_per_s']/1e6:.2f} M / Mitsuba independent {m_sps/1e6:.2f} M"
          f" = {sps[-1]:.3f} | bake adaptive {ba['wall_s']:.3f} s (RMSE {ba['rmse']:.5f}) / Mitsuba multijitter"
          f" 64 spp {mm['render_s']:.3f} s (RMSE {mm['rmse']:.5f}) = {time[-1]:.3f}")
print(f"paired rounds ({len(sps)}): samples/s ratio median {statistics.median(sps):.3f} ({min(sps):.3f}-{max(sps):.3f}),"
      f" target >= 1; time ratio median {statistics.median(time):.3f} ({min(time):.3f}-{max(time):.3f}), target <= 0.75")
PY
    ;;&
kits | all)
    # The material kits (scenes/materials/<kit>), each against its Mitsuba reference: Mitsuba 3
    # llvm_ad_rgb with independent, multijitter and ldsampler at 64 and 128 spp and orthogonal
    # at 49 and 121, then bake's default sampler; the summary gives Mitsuba's lowest 64-spp RMSE
    # among the first three, the fastest Mitsuba render that reaches it, and bake's.
    # (spheres-envmap has its own case below: its RMSE is a few fireflies'.)
    echo "== kits: load $(cut -d' ' -f1-3 /proc/loadavg)"
    for kit in lights-texture cornell-glass-metal; do
        ref=$PWD/tests/data/materials/$kit/reference.exr
        : > "$out/mitsuba-$kit.jsonl"
        for s in independent multijitter ldsampler orthogonal; do
            warm --scene "$SHARED/bench/materials/$kit" --sampler $s --spp 16
        done
        for s in independent multijitter ldsampler orthogonal; do
            spps="64 128"; [ $s = orthogonal ] && spps="49 121"
            for spp in $spps; do
                (cd "$out" && $run render mitsuba_cbox.py --scene "$SHARED/bench/materials/$kit" --variant llvm_ad_rgb \
                    --threads 2 --sampler $s --spp $spp --ref "$ref" 2>/dev/null | tail -1 \
                    | sed "s/^[^{]*{/{\"sampler\": \"$s\", /" >> "mitsuba-$kit.jsonl")
            done
        done
        $bake bench render scenes/materials/$kit/$kit.toml --threads 2 --spp 48,64,80,96,128 \
            --reference "$ref" --json > "$out/bake-$kit.json"
        # Adaptive sampling with the error in linear radiance (its thresholds are radiances, so
        # per kit; at most 1024 spp).
        case $kit in
            lights-texture) ad="0.003 0.004 0.006"; first=16 ;;
            *) ad="0.05 0.08 0.1"; first=32 ;;
        esac
        for t in $ad; do
            $bake bench render scenes/materials/$kit/$kit.toml --threads 2 --spp 1024 --adaptive $t \
                --adaptive-min-spp $first --adaptive-metric absolute --reference "$ref" --json \
                > "$out/bake-$kit-absolute-$t.json"
        done
    done
    echo "== load after: $(cut -d' ' -f1-3 /proc/loadavg)"
    python3 - "$out" <<'PY'
import glob, json, sys
d = sys.argv[1]
for kit in ["lights-texture", "cornell-glass-metal"]:
    m = [json.loads(l[l.index("{"):]) for l in open(f"{d}/mitsuba-{kit}.jsonl") if "{" in l]
    b = json.load(open(f"{d}/bake-{kit}.json"))["runs"]
    print(f"-- {kit}: renderer, sampler    spp   render s   RMSE     Msamples/s")
    for r in m:
        print(f"mitsuba {r['sampler']:12} {r['spp']:4} {r['render_s']:8.3f}  {r['rmse']:.5f}  {r['width']*r['height']*r['spp']/r['render_s']/1e6:6.2f}")
    for r in b:
        print(f"bake    sobol        {r['spp']:4} {r['wall_s']:8.3f}  {r['rmse']:.5f}  {r['samples_per_s']/1e6:6.2f}")
    ad = []
    for f in sorted(glob.glob(f"{d}/bake-{kit}-absolute-*.json")):
        j = json.load(open(f))
        r = dict(j["runs"][0], spp=f"{j['adaptive'][0]}: mean {j['runs'][0]['mean_spp']:.1f}")
        ad.append(r)
        print(f"bake    absolute {r['spp']:>16} {r['wall_s']:8.3f}  {r['rmse']:.5f}  "
              f"mean ({', '.join(f'{c:.5f}' for c in r['mean'])})")
    target = min(r["rmse"] for r in m if r["spp"] == 64 and r["sampler"] != "orthogonal")
    fast = min((r for r in m if r["rmse"] <= target), key=lambda r: r["render_s"])
    ok = [r for r in b if r["rmse"] <= target]
    line = (f"{kit}: target {target:.5f}; fastest Mitsuba render reaching it: {fast['sampler']} {fast['spp']} spp "
            f"in {fast['render_s']:.3f} s; ")
    if ok:
        r = min(ok, key=lambda r: r["wall_s"])
        line += f"bake {r['spp']} spp in {r['wall_s']:.3f} s = {r['wall_s']/fast['render_s']:.2f}x"
    else:
        line += "bake does not reach it at the spp run"
    ok = [r for r in ad if r["rmse"] <= target]
    if ok:
        r = min(ok, key=lambda r: r["wall_s"])
        line += f"; adaptive (absolute) {r['spp']} spp in {r['wall_s']:.3f} s = {r['wall_s']/fast['render_s']:.2f}x"
    print(line)
PY
    ;;&
envmap | all)
    # spheres-envmap: its plain RMSE is a few fireflies' (one run's 64-spp RMSE ranges over 2x),
    # so, as its README says, the masked RMSE (the 1 % of pixels with the largest reference
    # standard error left out, the same pixels for both renderers), and each figure the RMS
    # over seeds 1..4, each seed its own process; times are medians over the seeds.
    echo "== envmap: load $(cut -d' ' -f1-3 /proc/loadavg)"
    kit=spheres-envmap
    ref=$PWD/tests/data/materials/$kit/reference.exr
    : > "$out/mitsuba-$kit.jsonl"
    for s in independent multijitter ldsampler orthogonal; do
        warm --scene "$SHARED/bench/materials/$kit" --sampler $s --spp 16
    done
    for seed in 1 2 3 4; do
        for s in independent multijitter ldsampler orthogonal; do
            spps="64 128"; [ $s = orthogonal ] && spps="49 121"
            for spp in $spps; do
                (cd "$out" && $run render mitsuba_cbox.py --scene "$SHARED/bench/materials/$kit" --variant llvm_ad_rgb \
                    --threads 2 --sampler $s --spp $spp --seed $seed --ref "$ref" 2>/dev/null | tail -1 \
                    | sed "s/^[^{]*{/{\"sampler\": \"$s\", /" >> "mitsuba-$kit.jsonl")
            done
        done
        $bake bench render scenes/materials/$kit/$kit.toml --threads 2 --spp 48,64,96,128 --seed $seed \
            --reference "$ref" --reference-stderr "${ref%.exr}-stderr.exr" --json > "$out/bake-$kit-$seed.json"
        # Adaptive sampling in linear radiance, first check at 16 spp, at most 1024: the pixels
        # whose first samples hold a firefly are the ones that get more (its bias: below).
        for t in 0.1 0.3 0.5; do
            $bake bench render scenes/materials/$kit/$kit.toml --threads 2 --spp 1024 --adaptive $t \
                --adaptive-min-spp 16 --adaptive-metric absolute --seed $seed --reference "$ref" \
                --reference-stderr "${ref%.exr}-stderr.exr" --json > "$out/bake-$kit-$seed-absolute-$t.json"
        done
    done
    echo "== load after: $(cut -d' ' -f1-3 /proc/loadavg)"
    python3 - "$out" <<'PY'
import glob, json, math, statistics, sys
from collections import defaultdict
d, kit = sys.argv[1], "spheres-envmap"
rows = defaultdict(list)  # (renderer, sampler, spp) -> [(masked rmse, plain rmse, s)]
for l in open(f"{d}/mitsuba-{kit}.jsonl"):
    if "{" in l:
        r = json.loads(l[l.index("{"):])
        rows[("mitsuba", r["sampler"], r["spp"])].append((r["rmse_masked"], r["rmse"], r["render_s"]))
means = defaultdict(list)  # adaptive threshold -> [(mean spp, channel means)]
for seed in (1, 2, 3, 4):
    for r in json.load(open(f"{d}/bake-{kit}-{seed}.json"))["runs"]:
        rows[("bake", "sobol", r["spp"])].append((r["rmse_masked"], r["rmse"], r["wall_s"]))
    for f in sorted(glob.glob(f"{d}/bake-{kit}-{seed}-absolute-*.json")):
        t = f.rsplit("-", 1)[1][: -len(".json")]
        for r in json.load(open(f))["runs"]:
            rows[("bake", f"adaptive {t}", r["spp"])].append((r["rmse_masked"], r["rmse"], r["wall_s"]))
            means[t].append((r["mean_spp"], r["mean"]))
ref_mean = json.load(open(f"tests/data/materials/{kit}/reference.json"))["mean_radiance"]
rms = lambda xs: math.sqrt(sum(x * x for x in xs) / len(xs))
summ = {k: (rms([v[0] for v in vs]), rms([v[1] for v in vs]), statistics.median(v[2] for v in vs), len(vs))
        for k, vs in rows.items()}
print(f"-- {kit}: renderer, sampler    spp  seeds  render s (median)  masked RMSE (RMS)  plain RMSE (RMS)")
for (who, s, spp), (m, p, t, n) in sorted(summ.items()):
    print(f"{who:7} {s:12} {spp:4} {n:5} {t:12.3f}      {m:.5f}            {p:.5f}")
target = min(m for (who, s, spp), (m, p, t, n) in summ.items()
             if who == "mitsuba" and spp == 64 and s != "orthogonal")
reach = [(t, k) for k, (m, p, t, n) in summ.items() if k[0] == "mitsuba" and m <= target]
tm, km = min(reach)
line = (f"{kit}: target (masked, RMS over seeds) {target:.5f}; fastest Mitsuba render reaching it: "
        f"{km[1]} {km[2]} spp in {tm:.3f} s; ")
for name, pick in [("uniform", lambda s: s == "sobol"), ("adaptive", lambda s: s.startswith("adaptive"))]:
    ok = [(t, k) for k, (m, p, t, n) in summ.items() if k[0] == "bake" and pick(k[1]) and m <= target]
    if ok:
        tb, kb = min(ok)
        line += f"bake {name}: {kb[1]} {kb[2]} spp in {tb:.3f} s = {tb / tm:.2f}x; "
    else:
        line += f"bake {name} does not reach it; "
print(line)
for t, ms in sorted(means.items()):
    spp = sum(m[0] for m in ms) / len(ms)
    bias = [sum(m[1][c] for m in ms) / len(ms) / ref_mean[c] - 1 for c in range(3)]
    print(f"bake adaptive {t}: mean {spp:.1f} spp; channel means against the reference's: "
          + ", ".join(f"{100 * b:+.2f}%" for b in bias) + " (mean over the seeds)")
PY
    ;;&
speed | all)
    # Samples/s, bake's default sampler against Mitsuba's independent one (Mitsuba's fastest
    # per sample), 64 spp at each scene's resolution, 2 threads, render time only; per round
    # Mitsuba then bake, the order of the kits fixed; the median of the per-round ratios.
    rounds=${ROUNDS:-5}
    echo "== speed: load $(cut -d' ' -f1-3 /proc/loadavg)"
    : > "$out/speed.jsonl"
    for kit in cornell-box spheres-envmap cornell-glass-metal lights-texture thinlens; do
        if [ $kit = cornell-box ]; then
            scene="$SHARED/bench/cornell-box"; toml=scenes/cornell-box/cornell-box.toml
        else
            scene="$SHARED/bench/materials/$kit"; toml=scenes/materials/$kit/$kit.toml
        fi
        warm --scene "$scene" --sampler independent --spp 64
        for r in $(seq "$rounds"); do
            (cd "$out" && $run render mitsuba_cbox.py --scene "$scene" --variant llvm_ad_rgb --threads 2 \
                --sampler independent --spp 64 2>/dev/null | tail -1 \
                | sed "s/^[^{]*{/{\"who\": \"mitsuba\", \"kit\": \"$kit\", /" >> speed.jsonl)
            $bake bench render $toml --threads 2 --spp 64 --json \
                | python3 -c "import json,sys; r=json.load(sys.stdin); r=dict(r['runs'][0], who='bake', kit='$kit', lanes=r['lanes']); print(json.dumps(r))" \
                >> "$out/speed.jsonl"
        done
    done
    echo "== load after: $(cut -d' ' -f1-3 /proc/loadavg)"
    mkdir -p benches/results
    python3 - "$out" "$bake" "$(git rev-parse --short HEAD)" <<'PY'
import datetime, json, statistics, sys
d, bake, rev = sys.argv[1:4]
rows = [json.loads(l[l.index("{"):]) for l in open(f"{d}/speed.jsonl") if "{" in l]
kits = list(dict.fromkeys(r["kit"] for r in rows))
day = datetime.date.today().isoformat()
lines = [f"# Samples/s against Mitsuba 3 ({day})", "",
         f"`bash benches/peers.sh speed` at {rev} ({bake}): 64 spp, 2 threads, render time only; bake's",
         "default sampler against Mitsuba 3.9.1 `llvm_ad_rgb` with its `independent` sampler, each Mitsuba",
         "configuration run once unmeasured first; per round Mitsuba then bake; M = million samples/s.", "",
         "| scene | rounds | bake M (best) | Mitsuba M (best) | bake / Mitsuba, median of rounds (range) | lanes |",
         "|---|---:|---:|---:|---|---:|"]
for kit in kits:
    m = [r for r in rows if r["kit"] == kit and r["who"] == "mitsuba"]
    b = [r for r in rows if r["kit"] == kit and r["who"] == "bake"]
    ms = [r["width"] * r["height"] * r["spp"] / r["render_s"] for r in m]
    bs = [r["samples_per_s"] for r in b]
    ratios = [y / x for x, y in zip(ms, bs)]
    lines.append(f"| {kit} | {len(ratios)} | {max(bs)/1e6:.2f} | {max(ms)/1e6:.2f} | "
                 f"**{statistics.median(ratios):.3f}** ({min(ratios):.3f}-{max(ratios):.3f}) | {b[0]['lanes']} |")
text = "\n".join(lines) + "\n"
print(text)
open(f"benches/results/speed-{day}.md", "w").write(text)
PY
    ;;&
align | all)
    echo "== align: load $(cut -d' ' -f1-3 /proc/loadavg)"
    # Open3D and cKDTree on the bunny (1 and 2 OpenMP threads) and on the 1M-point cloud,
    # which the script also writes for us to run on.
    (cd "$out" && $run image_icp icp_ref.py --no-big --no-kdtree --omp-threads 1 --out icp-omp1 > icp-omp1.log 2>&1)
    (cd "$out" && $run image_icp icp_ref.py --big-repeats 1 --out icp > icp.log 2>&1)
    big="$out/icp/data/surf1000000_source.npy $out/icp/data/surf1000000_target.npy"
    $bake bench align --json --big $big > "$out/bake-align.json"
    echo "== load after: $(cut -d' ' -f1-3 /proc/loadavg)"
    cat "$out/bake-align.json"
    ls "$out"/icp-omp1/*.json "$out"/icp/*.json
    ;;
esac
