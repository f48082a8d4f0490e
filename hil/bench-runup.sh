#!/bin/bash
# Speed figures of this machine for the offline simulation (release build):
#  1. the full RSM run-up (250 s, 0 -> 25 Hz at 0.1 Hz/s, all forces, relay amplifiers, built-in
#     controller) at 10 kHz with 1 substep and at the rig's own 5 kHz with 2 substeps: real-time
#     factor as printed by `amb-hil simulate` (target >= 100x on one core);
#  2. a 4-variant sweep of that run-up on 1 thread and on N threads: wall-time ratio
#     (target >= 0.8 N). Other load on the machine shows directly in both; check `uptime`.
# Usage: hil/bench-runup.sh [N]   (from the repository root)
set -euo pipefail
N=${1:-$(nproc)}
cargo build --release --quiet
B=target/release/amb-hil
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
uptime
$B -q simulate --rig hil/rsm.toml --scenario hil/scenarios/runup-0.1hz.toml --no-plots \
  --out "$OUT/10k" --set loop.rate_hz=10000 --set loop.substeps=1 | sed -n 1p
$B -q simulate --rig hil/rsm.toml --scenario hil/scenarios/runup-0.1hz.toml --no-plots \
  --out "$OUT/5k" | sed -n 1p
sweep() {
  local start end
  start=$(date +%s.%N)
  $B -q sweep --rig hil/rsm.toml --scenario hil/scenarios/runup-0.1hz.toml \
    --set inner_damping.log_decrement=0.05,0.1 --set amplifier.dead_zone=0.1,0.2 \
    --jobs "$1" --out "$OUT/sweep$1" > /dev/null
  end=$(date +%s.%N)
  echo "$end - $start" | bc
}
t1=$(sweep 1)
tn=$(sweep "$N")
echo "sweep of 4 run-ups: 1 thread ${t1} s, $N threads ${tn} s, speed-up $(echo "scale=2; $t1 / $tn" | bc) (target >= $(echo "scale=2; 0.8 * $N" | bc))"
