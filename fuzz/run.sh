#!/usr/bin/env bash
# Runs every fuzz target for SECONDS (default 300), two at a time, seeded with the real
# files of the repository and ../shared/data, and prints each target's executions.
#   bash fuzz/run.sh [SECONDS] [TARGET...]
# Needs a nightly toolchain and cargo-fuzz: `cargo +nightly install cargo-fuzz`.
# Findings land in fuzz/artifacts/TARGET/; corpora grow in fuzz/corpus/TARGET/.
set -euo pipefail
cd "$(dirname "$0")"
secs=${1:-300}
shift || true
shared=${FACECAP_SHARED:-../../shared/data}
all=(asf asf3d pts scheme triangulation svs opencv_yaml obj strings stream amf settings camera_decode)
targets=("${@:-${all[@]}}")
if [ $# -eq 0 ]; then targets=("${all[@]}"); fi

seed() { # seed TARGET FILE...: copy (up to 200) files into the target's corpus
    local t=$1; shift
    mkdir -p "corpus/$t"
    local n=0
    for f in "$@"; do
        [ -f "$f" ] || continue
        cp "$f" "corpus/$t/$(basename "$f")" 2>/dev/null || true
        n=$((n + 1))
        if [ $n -ge 200 ]; then break; fi
    done
    return 0
}
shopt -s nullglob globstar
seed asf "$shared"/imm-frontal/*.asf "$shared"/icaam-cootes/*.asf
seed asf3d ../tests/golden/**/*.asf3d ../data/**/*.asf3d
seed pts ../crates/**/*.pts
seed scheme ../crates/facecap-core/schemes/*.toml
seed triangulation "$shared"/icaam-cootes/triangulation.txt
seed svs ../crates/**/*.ini ../data/**/*.ini
seed opencv_yaml "$shared"/opencv-stereo/*.yml
seed obj ../data/puppet/*.obj "$shared"/mediapipe-face/*.obj
seed strings ../data/puppet/*.strings
seed stream ../tests/golden/**/*.stream
seed amf
seed settings
seed camera_decode
# A small face-synth database gives calibration files and shapes of every kind.
if [ -x ../target/release/face-synth ]; then
    ../target/release/face-synth --out seeds-db --subjects 1 --expressions neutral,surprise \
        --supersampling 1 -q 2>/dev/null || true
    seed svs seeds-db/rig.ini
    seed opencv_yaml seeds-db/rig.yml
    seed asf3d seeds-db/faces/*.asf3d
    seed asf seeds-db/faces/*.asf
fi
# Inline seeds where the repository holds no file of the kind.
printf 'levels = 3\nchannels = "edge"\nreference_width = 90\n' > corpus/settings/seed.toml
printf '# facecap stream v5\n#%% points 3\n#%% size 640 480\nf0\tconverged\t-\t0.1\t0.1\t0.2\t0\t0.3\t0.2\t0\t0.2\t0.3\t0\n' > corpus/stream/seed.txt
printf '\x00\x04\x04%s' "$(head -c 64 /dev/zero | tr '\0' 'x')" > corpus/camera_decode/yuyv
cargo +nightly fuzz build 2>&1 | tail -1
run() {
    local t=$1
    local out
    out=$(cargo +nightly fuzz run "$t" "corpus/$t" -- -max_total_time="$secs" -rss_limit_mb=2048 -max_len=65536 2>&1 || true)
    local done_line
    done_line=$(grep -E "^Done [0-9]+ runs" <<<"$out" | tail -1)
    local crash
    crash=$(grep -cE "ERROR: libFuzzer|panicked|SUMMARY: " <<<"$out" || true)
    printf '%-14s %s  findings: %s\n' "$t" "${done_line:-no summary}" "$crash"
}
for ((i = 0; i < ${#targets[@]}; i += 2)); do
    run "${targets[i]}" &
    if [ $((i + 1)) -lt ${#targets[@]} ]; then run "${targets[i + 1]}" & fi
    wait
done
