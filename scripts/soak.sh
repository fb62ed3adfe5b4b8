#!/usr/bin/env bash
# Soak test of the daemon's crash safety: kill -9 a run at random moments (during checkpoint
# writes too), resume it with 1 and 2 threads in turn, and compare the finished run byte for
# byte with the same config run without interruption. Long: not part of `cargo test`.
#
#   scripts/soak.sh [CYCLES] [ITSDEM]
#
# CYCLES (default 100) kill/resume cycles; ITSDEM is the binary (default: target/release/itsdem,
# built with `cargo build --release`). Needs jq. Exits 0 when the results are identical.
set -euo pipefail

cycles=${1:-100}
bin=${2:-target/release/itsdem}
here=$(cd "$(dirname "$0")/.." && pwd)
work=$(mktemp -d)
trap 'for p in $(jq -r ".pid // empty" "$work/runs/soak/state.json" 2>/dev/null); do kill -9 "$p" 2>/dev/null || true; done; rm -rf "$work"' EXIT

# The smoke config loaded 100 times slower: long enough for the cycles, with checkpoints every
# second so that many kills land in or near a checkpoint write.
awk '/^rate_mm_per_min/ { printf "rate_mm_per_min = %.6f\n", $3 / 100; next } { print }' \
    "$here/configs/smoke.toml" > "$work/soak.toml"

echo "reference: simulate without interruption"
"$bin" simulate "$work/soak.toml" --threads 1 --out "$work/reference" > /dev/null

runs="$work/runs"
state() { "$bin" status soak --json --dir "$runs" | jq -r .state; }
newest_step() { jq -r '.checkpointed_step // 0' "$runs/soak/state.json"; }
wait_free() {
    # The lock is free once status no longer reports a live daemon.
    for _ in $(seq 600); do
        case $(state) in running | paused) sleep 0.05 ;; *) return 0 ;; esac
    done
    echo "the killed daemon still holds the run" >&2
    exit 1
}

"$bin" run "$work/soak.toml" --name soak --threads 1 --checkpoint-every 1s --dir "$runs" > /dev/null
kills=0
mid_write=0
for cycle in $(seq "$cycles"); do
    [ "$(state)" = finished ] && break
    # Wait for a checkpoint newer than the last one (so that the run moves on), then kill at
    # a random moment within the next 1.5 s.
    before=$(newest_step)
    for _ in $(seq 600); do
        [ "$(newest_step)" != "$before" ] && break
        [ "$(state)" = finished ] && break
        sleep 0.05
    done
    [ "$(state)" = finished ] && break
    sleep "0.$(printf '%03d' $((RANDOM % 1000)))"
    if [ $((RANDOM % 2)) = 0 ]; then sleep 0.5; fi
    pid=$(jq -r .pid "$runs/soak/state.json")
    kill -9 "$pid" 2> /dev/null && kills=$((kills + 1))
    wait_free
    # A temporary file left behind shows that the kill interrupted a write.
    if [ -n "$(find "$runs/soak" -name '.tmp*' -print -quit)" ]; then mid_write=$((mid_write + 1)); fi
    [ "$(state)" = finished ] && break
    threads=$((cycle % 2 + 1))
    "$bin" resume soak --threads "$threads" --dir "$runs" > /dev/null
done
echo "$kills kills; letting the run finish"
for _ in $(seq 36000); do
    case $(state) in
        finished) break ;;
        crashed-resumable) "$bin" resume soak --dir "$runs" > /dev/null ;;
    esac
    sleep 0.1
done

same=yes
strip() { jq 'del(.wall_s)' "$1"; }
cmp -s "$runs/soak/history.csv" "$work/reference/history.csv" || same=no
[ "$(strip "$runs/soak/summary.json")" = "$(strip "$work/reference/summary.json")" ] || same=no
diff -rq "$runs/soak/frames" "$work/reference/frames" > /dev/null || same=no
leftovers=$(find "$runs/soak" -name '.tmp*' | wc -l)
corrupt=$(find "$runs/soak" -name '*.corrupt*' | wc -l)
echo "soak: $kills kill -9 / resume cycles ($mid_write interrupted a write), threads 1 and 2 in turn: byte-identical to the uninterrupted run: $same; temporaries left: $leftovers; checkpoints set aside: $corrupt"
[ "$same" = yes ]
