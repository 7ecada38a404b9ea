#!/usr/bin/env bash
# Side-by-side measurements of bake against its peers, in one run on one machine (the machine
# is shared and noisy: only the ratios in one run mean anything).
#
#   bash benches/peers.sh rays      # bake bench rays vs Embree 4.4 (single thread)
#   bash benches/peers.sh cbox      # Cornell box time-to-RMSE vs Mitsuba 3 (scalar_rgb, llvm_ad_rgb)
#   bash benches/peers.sh align     # ICP + kd-tree vs Open3D 0.20 and SciPy cKDTree (bunny and 1M points)
#
# Needs the project's shared peer scripts beside the repo (../shared/peers; set SHARED=...) with
# their environments set up: sh ../shared/peers/setup.sh render
set -euo pipefail
cd "$(dirname "$0")/.."
SHARED=$(cd "${SHARED:-../shared}" && pwd)
run="sh $SHARED/peers/run"
out=target/peers
mkdir -p "$out"
cargo build --release --quiet
bake=target/release/bake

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
    echo "== cbox: load $(cut -d' ' -f1-3 /proc/loadavg)"
    ref=tests/data/reference.exr
    (cd "$out" && $run render mitsuba_table.py --ref "$OLDPWD/$ref" --spp 16 64 256 --variants scalar_rgb llvm_ad_rgb > mitsuba-table.txt 2>&1) || cat "$out/mitsuba-table.txt"
    $bake bench render scenes/cornell-box/cornell-box.toml --spp 8,16,24,32,64,256 --reference $ref --json > "$out/bake-cbox.json"
    echo "== load after: $(cut -d' ' -f1-3 /proc/loadavg)"
    cat "$out/mitsuba-table.txt" | grep -E "scalar_rgb|llvm_ad_rgb" || true
    python3 - "$out" <<'PY'
import json, sys
b = json.load(open(f"{sys.argv[1]}/bake-cbox.json"))
for r in b["runs"]:
    print(f"bake {r['spp']:4} spp: {r['wall_s']:.3f} s, RMSE {r['rmse']:.5f}")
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
