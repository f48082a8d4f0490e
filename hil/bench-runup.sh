#!/bin/bash
# Speed figures of this machine for the offline simulation (release build):
#  1. the full RSM run-up (250 s, 0 -> 25 Hz at 0.1 Hz/s, all forces, relay amplifiers, built-in
#     controller, telemetry at its default decimation) at 10 kHz with 1 substep and at the
#     rig's own 5 kHz with 2 substeps: wall time and real-time factor as printed by
#     `amb-hil simulate` (the steps until telemetry.csv is complete; its writer thread formats
#     the rows meanwhile) and the wall time per step (target >= 1000x at 10 kHz);
#  2. when ROSS 2.3.0 is installed, in the same run: ROSS's 24-mode pseudo-modal run-up of the
#     same rotor (tests/data/reference/rsm_rotor.toml, Newmark at 1 ms; tools/ross_runup.py)
#     and the ratio of the two wall times. ROSS is found as the python in $AMB_HIL_ROSS_PYTHON,
#     else ~/.cache/amb-hil/ross/bin/python; install it with
#       python3 -m venv ~/.cache/amb-hil/ross
#       ~/.cache/amb-hil/ross/bin/pip install ross-rotordynamics==2.3.0 'plotly<7'
#  3. a 4-variant sweep of that run-up on 1 thread and on N threads: wall-time ratio
#     (target >= 0.8 N); SWEEP=0 skips it. Other load on the machine shows directly in all of
#     them; check `uptime`.
# Usage: hil/bench-runup.sh [N]   (from the repository root)
set -euo pipefail
N=${1:-$(nproc)}
cargo build --release --quiet
B=target/release/amb-hil
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
uptime
runup() {
  # Not -q: that also drops the summary line read here.
  $B simulate --rig hil/rsm.toml --scenario hil/scenarios/runup-0.1hz.toml --no-plots \
    --out "$OUT/$1" "${@:2}" | sed -n 1p
}
wall() { sed -E 's/.* simulated in ([0-9.]+) s .*/\1/' <<< "$1"; }
per_step() {
  local steps
  steps=$(sed -E 's/.*: ([0-9]+) steps,.*/\1/' <<< "$1")
  echo "$(echo "scale=0; 1000000000 * $(wall "$1") / $steps" | bc) ns per step"
}
# "met" or "not met" for a figure that should be at least TARGET: at_least VALUE TARGET
at_least() { if [ "$(echo "$1 >= $2" | bc)" = 1 ]; then echo met; else echo "not met"; fi; }
fast=$(runup 10k --set loop.rate_hz=10000 --set loop.substeps=1)
rt=$(sed -E 's/.*\(([0-9.]+)× real time\).*/\1/' <<< "$fast")
echo "10 kHz, 1 substep: $fast, $(per_step "$fast"); target ≥ 1000× real time: $(at_least "$rt" 1000)"
rig=$(runup 5k)
echo "5 kHz, 2 substeps: $rig, $(per_step "$rig")"
PY=${AMB_HIL_ROSS_PYTHON:-$HOME/.cache/amb-hil/ross/bin/python}
if [ -x "$PY" ] && "$PY" -c 'import ross' > /dev/null 2>&1; then
  ross=$("$PY" tools/ross_runup.py --modes 24 2> /dev/null | grep '^ross ')
  t_ross=$(sed -E 's/.*: ([0-9.]+) s$/\1/' <<< "$ross")
  t_amb=$(wall "$fast")
  ratio=$(echo "scale=1; $t_ross / $t_amb" | bc)
  echo "$ross (250 s run-up of the same rotor at 1 ms steps); amb-hil at 10 kHz: $t_amb s;" \
    "amb-hil is ${ratio}x faster; target ≥ 30×: $(at_least "$ratio" 30)"
else
  echo "ROSS not installed (no python with 'import ross' at $PY): no comparison"
fi
if [ "${SWEEP:-1}" != 0 ]; then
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
fi
