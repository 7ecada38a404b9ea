#!/usr/bin/env bash
# Whole-process A/B runs of two bake binaries, the way issue #15's criteria are measured (the
# machine is shared and noisy: only ratios from alternating runs in one session mean anything).
#
#   bash benches/ab.sh scene SCENE BIN_A BIN_B [ROUNDS]  # a scene's frames, e.g. the showreel
#   bash benches/ab.sh flythrough BIN_A BIN_B [ROUNDS]   # scene scenes/flythrough/flythrough.toml
#   bash benches/ab.sh tiny BIN [PAIRS]                   # 500 against 5,000 tiny frames
#
# scene: each round runs both binaries on the scene (its frames, all cores, PNG into a fresh
# folder), the first of the pair alternating, and prints B's time over A's; the summary is
# the median ratio and its range (ROUNDS default 4).
# tiny: `--spp 1 --resolution 8x8` Cornell-box frames into a fresh folder, `sync; sleep 2`
# before each run so one run's writes do not land in the next; per pair the time of 5,000
# frames over that of 500 (PAIRS default 3; #15 asks for at most 12x).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
abs() { echo "$(cd "$(dirname "$1")" && pwd)/$(basename "$1")"; }
seconds() { # seconds BIN ARGS...: wall time of one run, its frames into a fresh folder
    local s e d
    d=$(mktemp -d)
    s=$(date +%s.%N)
    "$@" -o "$d/f_{frame:05}.png" -q >/dev/null
    e=$(date +%s.%N)
    rm -rf "$d"
    awk -v s="$s" -v e="$e" 'BEGIN { print e - s }'
}
ratio() { awk -v x="$1" -v y="$2" 'BEGIN { print x / y }'; }
summary() { # the median and range of the ratios on stdin
    sort -g | awk '{ r[NR] = $1 } END {
        m = (NR % 2) ? r[(NR + 1) / 2] : (r[NR / 2] + r[NR / 2 + 1]) / 2
        printf "median %.3f (%.3f-%.3f) over %d\n", m, r[1], r[NR], NR }'
}

case "${1:-}" in
flythrough | scene)
    if [ "$1" = flythrough ]; then
        scene=$root/scenes/flythrough/flythrough.toml
    else
        scene=$(abs "$2")
        shift
    fi
    a=$(abs "$2")
    b=$(abs "$3")
    rounds=${4:-4}
    echo "scene: $scene"
    echo "A: $a"
    echo "B: $b"
    echo "load $(cut -d' ' -f1-3 /proc/loadavg)"
    ratios=()
    for r in $(seq "$rounds"); do
        declare -A t=()
        order=(A B)
        [ $((r % 2)) = 0 ] && order=(B A)
        for k in "${order[@]}"; do
            bin=$a
            [ "$k" = B ] && bin=$b
            t[$k]=$(seconds "$bin" "$scene")
        done
        ratios+=("$(ratio "${t[B]}" "${t[A]}")")
        printf "round %d: A %.2f s  B %.2f s  B/A %.3f\n" "$r" "${t[A]}" "${t[B]}" "${ratios[-1]}"
        unset t
    done
    printf "%s\n" "${ratios[@]}" | summary | sed 's/^/B\/A time: /'
    ;;
tiny)
    bin=$(abs "$2")
    pairs=${3:-3}
    echo "bake: $bin"
    ratios=()
    for p in $(seq "$pairs"); do
        declare -A t=()
        for n in 500 5000; do
            sync
            sleep 2
            t[$n]=$(seconds "$bin" "$root/scenes/cornell-box/cornell-box.toml" --spp 1 --resolution 8x8 --frames "0..$n")
        done
        ratios+=("$(ratio "${t[5000]}" "${t[500]}")")
        printf "pair %d: 500 frames %.2f s, 5000 frames %.2f s: %.1fx\n" "$p" "${t[500]}" "${t[5000]}" "${ratios[-1]}"
        unset t
    done
    printf "%s\n" "${ratios[@]}" | summary | sed 's/^/5000\/500 time: /'
    ;;
*)
    sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
    ;;
esac
