#!/usr/bin/env bash
# Fault injection against the release binaries (opt-in; not part of `cargo test`):
# kill -9 at random moments, a file-size limit (a full disk), closed pipes, FIFO and
# device destinations made in a temporary folder. After each fault the invariants are
# checked: no destination damaged (old content or a whole new file), no half file, no
# stale temporary file once the next run has written into the folder, an interrupted
# run recognisable as such.
#
#   cargo build --release --workspace --bins && bash tests/faults.sh [KILLS_PER_TOOL]
#
# Never touches the system's /dev/null: device destinations are made with mknod in the
# temporary folder (root only; skipped otherwise).
set -uo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=$root/target/release
kills=${1:-10}
for t in face-synth aam-build aam-track stereo-annotate puppet-render; do
    [ -x "$bin/$t" ] || { echo "faults.sh: $bin/$t is missing; run cargo build --release --workspace --bins" >&2; exit 2; }
done
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"

runs=0 killed=0 checks=0 failed=0
check() { # check WHAT CONDITION...
    local what=$1; shift
    checks=$((checks + 1))
    if ! "$@"; then
        failed=$((failed + 1))
        echo "FAILED: $what" >&2
    fi
}
no_temp_files() { # no_temp_files DIR: no .NAME.tmpPID left
    [ -z "$(find "$1" -maxdepth 1 -name '.*.tmp[0-9]*' -print -quit)" ]
}
same_or_valid_model() { # the old model's bytes, or a model describe reads
    cmp -s "$1" old.amf || "$bin/aam-build" describe "$1" > /dev/null 2>&1
}
whole_shape() { # an .asf3d whose last content line is the host image or a point line
    [ -s "$1" ] && [ "$(tail -c 1 "$1" | od -An -c | tr -d ' ')" = '\n' ]
}
whole_pc2() { # a PC2 whose size is what its header promises
    python3 - "$1" <<'PY'
import struct, sys, os
b = open(sys.argv[1], 'rb').read()
if len(b) < 32 or b[:12] != b'POINTCACHE2\0':
    sys.exit(1)
nv, nf = struct.unpack('<i', b[16:20])[0], struct.unpack('<i', b[28:32])[0]
sys.exit(0 if len(b) == 32 + 12 * nv * nf else 1)
PY
}
kill_at_random() { # kill_at_random MAX_SECONDS CMD...: starts CMD, kills it at a random moment
    local max=$1; shift
    "$@" > /dev/null 2>&1 &
    local pid=$!
    sleep "$(awk -v m="$max" -v r="$RANDOM" 'BEGIN { printf "%.3f", m * r / 32768 }')"
    if kill -9 "$pid" 2> /dev/null; then killed=$((killed + 1)); fi
    wait "$pid" 2> /dev/null
    runs=$((runs + 1))
}

echo "faults.sh: data in $work"
"$bin/face-synth" --out db --subjects 3 --supersampling 1 --sequence 12 -q || exit 2
"$bin/aam-build" 'db/faces/*.asf3d' --scheme facecap-sparse -o old.amf -q || exit 2
frames=db/sequence

# aam-build: kills while it builds and writes over an old model.
mkdir -p m
for _ in $(seq "$kills"); do
    cp old.amf m/model.amf
    kill_at_random 3 "$bin/aam-build" 'db/faces/*.asf3d' --scheme facecap-sparse -o m/model.amf -q
    check "aam-build kill: model old or whole" same_or_valid_model m/model.amf
done
# A file-size limit (a full disk): the write is stopped part way (SIGXFSZ), leaving its
# temporary file; the old model stays.
cp old.amf m/model.amf
(ulimit -f 64; exec "$bin/aam-build" 'db/faces/*.asf3d' --scheme facecap-sparse -o m/model.amf -q) > /dev/null 2>&1
runs=$((runs + 1))
check "aam-build over the file-size limit: old model intact" cmp -s m/model.amf old.amf
left=$(find m -maxdepth 1 -name '.*.tmp[0-9]*' | wc -l)
echo "faults.sh: $left temporary file(s) left by the stopped and killed writes in m/"
# The next run into the folder removes them (their processes are gone).
"$bin/aam-build" 'db/faces/s00_*.asf3d' 'db/faces/s01_*.asf3d' --scheme facecap-sparse -o m/other.amf -q
runs=$((runs + 1))
check "aam-build: stale temporary files removed by the next run" no_temp_files m

# aam-track: kills mid-take; every written shape whole; the summary lists only frames
# whose shape exists.
for _ in $(seq "$kills"); do
    rm -rf t
    kill_at_random 2 "$bin/aam-track" old.amf --out t --overlay t/ov "$frames" -q
    if [ -d t ]; then
        for s in t/*.asf3d; do [ -e "$s" ] && check "aam-track kill: $s whole" whole_shape "$s"; done
        if [ -f t/summary.csv ]; then
            while IFS=, read -r name _; do
                [ "$name" = frame ] && continue
                check "aam-track kill: summary row $name has its shape" test -f "t/$name.asf3d"
            done < t/summary.csv
        fi
    fi
done
"$bin/aam-track" old.amf --out t --overlay t/ov "$frames" -q
runs=$((runs + 1))
check "aam-track: stale temporary files removed (shapes)" no_temp_files t
check "aam-track: stale temporary files removed (overlays)" no_temp_files t/ov
n_frames=$(ls "$frames"/*.png | wc -l)
check "aam-track: a whole run's summary has every frame" test "$(($(wc -l < t/summary.csv) - 1))" -eq "$n_frames"

# Closed pipes: quiet, exit 0.
"$bin/aam-build" describe old.amf 2> err.txt | head -c 10 > /dev/null
st=${PIPESTATUS[0]}
runs=$((runs + 1))
check "describe | head: exit 0" test "$st" -eq 0
check "describe | head: nothing on stderr" test ! -s err.txt
"$bin/aam-track" old.amf --out tp "$frames" --stdout -q 2> err.txt | head -n 3 > /dev/null
st=${PIPESTATUS[0]}
runs=$((runs + 1))
check "aam-track --stdout | head: exit 0" test "$st" -eq 0
check "aam-track --stdout | head: nothing on stderr" test ! -s err.txt

# stereo-annotate batch: kills; every written shape whole.
for _ in $(seq "$kills"); do
    rm -rf sa
    kill_at_random 1 "$bin/stereo-annotate" batch --calib db/rig.ini --left-landmarks 'db/faces/*.asf' --out sa -q
    for s in sa/*.asf3d; do [ -e "$s" ] && check "stereo-annotate kill: $s whole" whole_shape "$s"; done
done

# puppet-render: kills while writing a PC2 over an old one.
"$bin/puppet-render" --puppet "$root/data/puppet/head.obj" --strings "$root/data/puppet/head.strings" \
    --pc2 old.pc2 t/*.asf3d > /dev/null 2>&1
runs=$((runs + 1))
check "puppet-render: a PC2" whole_pc2 old.pc2
mkdir -p p
for _ in $(seq "$kills"); do
    cp old.pc2 p/take.pc2
    kill_at_random 1 "$bin/puppet-render" --puppet "$root/data/puppet/head.obj" \
        --strings "$root/data/puppet/head.strings" --pc2 p/take.pc2 t/*.asf3d
    check "puppet-render kill: PC2 old or whole" whole_pc2 p/take.pc2
done

# A FIFO destination is written through, never replaced.
mkfifo p/pipe.pc2
cat p/pipe.pc2 > got.pc2 &
reader=$!
"$bin/puppet-render" --puppet "$root/data/puppet/head.obj" --strings "$root/data/puppet/head.strings" \
    --pc2 p/pipe.pc2 t/*.asf3d > /dev/null 2>&1
wait "$reader"
runs=$((runs + 1))
check "FIFO destination: still a FIFO" test -p p/pipe.pc2
check "FIFO destination: the reader got the whole PC2" cmp -s got.pc2 old.pc2

# A folder the tool may not write (read-only to it: run as nobody where this runs as
# root, which ignores permissions): a clean error, the old model intact, nothing left.
mkdir -p ro
cp old.amf ro/model.amf
chmod 555 ro
chmod 444 ro/model.amf
as_user=()
if [ "$(id -u)" = 0 ] && command -v setpriv > /dev/null; then
    as_user=(setpriv --reuid=nobody --regid=nogroup --clear-groups)
    chmod 755 "$work"
fi
if [ "$(id -u)" != 0 ] || [ ${#as_user[@]} -gt 0 ]; then
    "${as_user[@]}" "$bin/aam-build" 'db/faces/*.asf3d' --scheme facecap-sparse -o ro/model.amf -q 2> err.txt
    st=$?
    runs=$((runs + 1))
    check "read-only folder: exit code 2" test "$st" -eq 2
    check "read-only folder: the error names the model" grep -q "ro/model.amf" err.txt
    check "read-only folder: old model intact" cmp -s ro/model.amf old.amf
    check "read-only folder: nothing left" no_temp_files ro
fi
chmod 755 ro

# A device destination (root only): written through, still a device.
if [ "$(id -u)" = 0 ]; then
    mknod p/null c 1 3
    "$bin/aam-build" 'db/faces/*.asf3d' --scheme facecap-sparse -o p/null -q
    runs=$((runs + 1))
    check "device destination: still a character device" test -c p/null
fi

echo "faults.sh: $runs runs, $killed killed, $checks invariants checked, $failed failed"
[ "$failed" -eq 0 ]
