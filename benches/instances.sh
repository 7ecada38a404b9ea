#!/usr/bin/env bash
# Instances against flattened copies, in one run:
#  1. N copies of the shipped bunny side by side (a 12 x 12 grid for N = 144), as the scale
#     issue measured them: whole process (`/usr/bin/time -v`: wall, peak RSS) rendering
#     640x360 at 4 spp on 2 threads, with `--instances always` and `--instances never`,
#     `bake bench memory`'s parts, `bake bench render`'s samples/s at 16 spp, and the two
#     images' difference (`bake diff`);
#  2. scenes/instances/bunny-field.toml (160,002 bunnies) at 1920x1080, 16 spp: load and
#     build, peak RSS, Msamples/s; beside it the same unique meshes flattened (the field's
#     bunny placed once, its ground), rendered alike.
#
#   bash benches/instances.sh        # writes benches/results/instances-<date>.md
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q
bin=$PWD/target/release/bake
out=$PWD/target/instances-bench
mkdir -p "$out" benches/results
table=benches/results/instances-$(date +%F).md
bunny=$PWD/scenes/assets/stanford-bunny.obj.gz
threads=${THREADS:-2}

# A scene of N bunnies in a grid: the first a [[mesh]], the others [[instance]]s of it.
grid() {
    local n=$1 side
    side=$(python3 -c "import math; print(math.ceil(math.sqrt($n)))")
    cat <<EOF
[output]
resolution = [640, 360]
[render]
spp = 4
seed = 1
[camera]
position = [$(python3 -c "print(0.1 * $side)"), $(python3 -c "print(0.12 * $side + 0.2)"), $(python3 -c "print(0.25 * $side + 0.4)")]
look_at = [$(python3 -c "print(0.1 * $side)"), 0.05, $(python3 -c "print(0.1 * $side)")]
vfov = 45
[environment]
radiance = [0.6, 0.7, 0.8]
[[material]]
name = "clay"
albedo = [0.8, 0.62, 0.45]
[[mesh]]
name = "bunny"
file = "$bunny"
material = "clay"
EOF
    if [ "$n" -gt 1 ]; then
        echo "[[instance]]"
        echo "of = \"bunny\""
        echo "transforms = ["
        python3 -c "
for k in range(1, $n):
    print('  { translation = [%g, 0, %g] },' % (0.2 * (k % $side), 0.2 * (k // $side)))"
        echo "]"
    fi
}

# wall seconds and peak RSS (GB) of a command, from /usr/bin/time -v.
timed() {
    local log=$out/time.log
    /usr/bin/time -v "$@" > /dev/null 2> "$log"
    local wall rss
    wall=$(awk -F': ' '/Elapsed \(wall clock\)/ { n = split($2, a, ":"); s = 0; for (i = 1; i <= n; i++) s = s * 60 + a[i]; print s }' "$log")
    rss=$(awk -F': ' '/Maximum resident set size/ { printf "%.2f", $2 / 1048576 }' "$log")
    echo "$wall $rss"
}

mb() { python3 -c "print('%.1f' % (($1) / 1048576))"; }

json() { python3 -c "import json, sys; d = json.load(sys.stdin); print(' '.join(str(d[k]) for k in sys.argv[1:]))" "$@"; }

{
    echo "# Instances beside flattened copies ($(date +%F))"
    echo
    echo "\`bash benches/instances.sh\` at $(git rev-parse --short HEAD), $threads threads, release build."
    echo
    echo "## Copies of the bunny (640x360, 4 spp)"
    echo
    echo "| copies | triangles placed | mode | whole process (s) | peak RSS (GB) | trees (MB) | world + instances (MB) | Msamples/s at 16 spp | diff vs never |"
    echo "|---:|---:|---|---:|---:|---:|---:|---:|---|"
} > "$table"
for n in 1 16 144; do
    grid "$n" > "$out/grid-$n.toml"
    for mode in always never; do
        read -r wall rss < <(timed "$bin" "$out/grid-$n.toml" --instances "$mode" --threads "$threads" -o "$out/grid-$n-$mode.exr" -q)
        read -r tris trees world inst < <("$bin" bench memory "$out/grid-$n.toml" --instances "$mode" --json |
            json triangles tree_bytes world_bytes instance_bytes)
        msps=$("$bin" bench render "$out/grid-$n.toml" --instances "$mode" --spp 16 --threads "$threads" --json | json samples_per_s)
        echo "| $n | $tris | $mode | $wall | $rss | $(mb "$trees") | $(mb "$world + $inst") | $(python3 -c "print('%.3f' % ($msps / 1e6))") | |" >> "$table"
    done
    d=$("$bin" diff "$out/grid-$n-always.exr" "$out/grid-$n-never.exr" 2>&1 | tail -1)
    echo "| | | always vs never | | | | | | $d |" >> "$table"
done

field=scenes/instances/bunny-field.toml
flat=$out/field-unique.toml
# The same unique meshes flattened: the field's bunny placed once (visible), no instances.
sed -e '/^\[\[instance\]\]/,$d' -e 's/^visible = false/visible = true/' "$field" > "$flat"
sed -i "s#\.\./assets/#$PWD/scenes/assets/#" "$flat"
{
    echo
    echo "## The bunny field (1920x1080, 16 spp)"
    echo
    echo "| scene | objects | triangles placed | stored | load (s) | world and trees (s) | whole process (s) | peak RSS (GB) | Msamples/s |"
    echo "|---|---:|---:|---:|---:|---:|---:|---:|---:|"
} >> "$table"
for s in "$field" "$flat"; do
    read -r objs tris uniq load build < <("$bin" bench memory "$s" --json | json objects triangles unique_triangles load_s build_s)
    read -r wall rss < <(timed "$bin" "$s" --threads "$threads" -o "$out/field.png" -q)
    msps=$("$bin" bench render "$s" --threads "$threads" --json | json samples_per_s)
    printf '| %s | %s | %s | %s | %.2f | %.2f | %s | %s | %.3f |\n' "$(basename "$s")" "$objs" "$tris" "$uniq" "$load" "$build" "$wall" "$rss" \
        "$(python3 -c "print($msps / 1e6)")" >> "$table"
done
echo "wrote $table"
cat "$table"
