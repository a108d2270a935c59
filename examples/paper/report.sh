#!/usr/bin/env bash
# Record each model of full.sh that exists in OUT, simulate the network models of Tables I-II
# (with their figures) and of the further data draws (not the exact extension: its evaluation is too slow for 500
# trajectories), bound the LipNets of make_results.py's BOUNDED, then
# write RESULTS.md from the records.
#   bash examples/paper/report.sh OUT
# A record (results/NAME.json beside RESULTS.md, committed) is the model's `lipfit certify --json`
# row (the sweep's, when full.sh's sweep certified the model) plus its fit time, the lipfit
# version and the machine.  A model is recorded again only when its file is newer than its
# record, so the page accumulates over interrupted or partial runs and survives the loss of OUT.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="$(cd "$1" && pwd)"
results="${RESULTS:-$here/RESULTS.md}"
records="$(dirname "$results")/results"
figs="$(dirname "$results")/figs"
mkdir -p "$records" "$figs"
trap 'rm -f "$records"/*.json.tmp "$results.tmp" "$out"/certify_*.json.tmp' EXIT  # nothing half-written
cd "$out"
names() {  # names VAR LIST: make_results.py's model list LIST into the array VAR
  local listed
  listed="$(python "$here/make_results.py" names "$2")"
  mapfile -t "$1" <<< "$listed"
}
names models models
stale() { [ -f "$1" ] && { [ ! -f "$2" ] || [ "$1" -nt "$2" ]; }; }  # stale SOURCE RECORD
to_record=()
for m in "${models[@]}"; do
  if stale "$m.h5" "$records/$m.json"; then
    echo "== record $m"
    if stale "$m.h5" "certify_$m.json"; then  # the sweep's certificate (sweep_io.py collect) or a new one
      # shellcheck disable=SC2086
      lipfit certify "$m.h5" --test test.h5 ${CERTIFY_EXTRA:-} --json > "certify_$m.json.tmp"
      mv "certify_$m.json.tmp" "certify_$m.json"
    fi
    to_record+=("$m")
  fi
done
# one process writes every record (each whole or not at all)
[ "${#to_record[@]}" = 0 ] || python "$here/make_results.py" record "$out" "$records" "${to_record[@]}"

# FULL_JOBS simulations or bounds at a time (one a core, one torch thread each, as the sweep's fits)
jobs="${FULL_JOBS:-2}"
running=0
reap() {  # reap WHAT: wait for one spawned command; a failure stops the report
  wait -n || { echo "== a $1 failed" >&2; exit 1; }
  running=$((running - 1))
}
spawn() {  # spawn WHAT CMD...: CMD in the background once fewer than $jobs run
  local what="$1"
  shift
  [ "$running" -lt "$jobs" ] || reap "$what"
  "$@" &
  running=$((running + 1))
}
drain() {  # drain WHAT: wait for every spawned command
  while [ "$running" -gt 0 ]; do reap "$1"; done
}

# Figs. 2-4: 500 test initial conditions over 10 s, for the networks of Tables I and II with their
# figures (kept beside RESULTS.md), then for the networks of the further draws (figures not kept)
names plotted plotted
names simulated simulated
n_sim="${SIM_N:-500}"
t_final="${T_FINAL:-10}"
mkdir -p figs
simulate_one() {  # simulate_one NAME: one simulation, its record and its figures
  local m="$1" plot=()
  [[ " ${plotted[*]} " == *" $m "* ]] && plot=(--plot "figs/$m")
  lipfit simulate "$m.h5" --initial test.h5 --n "$n_sim" --t-final "$t_final" "${plot[@]}" \
    -o "traj_$m.h5" --json > "sim_$m.json"
  python "$here/make_results.py" record-simulation "sim_$m.json" > "$records/sim_$m.json.tmp"
  mv "$records/sim_$m.json.tmp" "$records/sim_$m.json"
  [ "${#plot[@]}" = 0 ] || cp "figs/$m"_*.png "$figs/"
}
for m in "${simulated[@]}"; do
  if stale "$m.h5" "$records/sim_$m.json"; then
    echo "== simulate $m"
    spawn simulation simulate_one "$m"
  fi
done
drain simulation
# the a-priori bounds (Corollary 1, and Proposition 1's simulation curves) of the bounded LipNets
bound_one() {  # bound_one NAME: `bound --check` and its record
  lipfit bound "$1.h5" --check --t-final "$t_final" --json > "bound_$1.json"
  python "$here/make_results.py" record-bound "bound_$1.json" > "$records/bound_$1.json.tmp"
  mv "$records/bound_$1.json.tmp" "$records/bound_$1.json"
}
names bounded bounded
for m in "${bounded[@]}"; do
  if stale "$m.h5" "$records/bound_$m.json"; then
    echo "== bound $m"
    spawn bound bound_one "$m"
  fi
done
drain bound
# The paper's theory measured (theory.py): the sup error's rate in N, the exact extension at every N
# and LipNet-P1 at a few, the noise's share at a few N, and Theorem 3's sample plan checked; each
# record is kept once written
python "$here/theory.py" rate "$records" --n "${THEORY_N:-100,300,1000,3000,10000,30000,100000}"
lipnet_n="${THEORY_LIPNET_N-300,1000}"
[ -z "$lipnet_n" ] || python "$here/theory.py" rate "$records" --method p1 --n "$lipnet_n" --seed 100
python "$here/theory.py" noise "$records" --n "${THEORY_NOISE_N:-100,1000,10000}" --noise "${THEORY_NOISE:-1}"
python "$here/theory.py" plan "$records" --target "${THEORY_TARGET:-10}"
if [ -n "${THEORY_EXPLAIN-1}" ]; then
  python "$here/theory.py" explain "$records"
  python "$here/theory.py" theorem1 "$records"
fi
python "$here/theory.py" figure "$records" "$figs"
python "$here/make_results.py" page "$records" > "$results.tmp"
mv "$results.tmp" "$results"
echo "wrote $results"
