#!/usr/bin/env bash
# Every experiment of the paper's numerical example (Tables I-III, Figs. 2-4), then RESULTS.md.
# Long: about 4 hours of CPU; with the default FULL_JOBS=2 fits run two at a time (one per core,
# one torch thread each), about 2 hours on a 2-core CPU.  Called by run.sh --full with the output
# folder; $FIT_EXTRA (set by run.sh --quick) is added to every network fit.
# A fit whose model file or record exists is skipped (FULL_REFIT=1 refits recorded ones), so an
# interrupted run continues where it stopped, even from a fresh clone; the report step
# (report.sh) records each finished model and marks the others "not run".
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="$1"
cd "$out"

# One experiment per line: model name, then its `lipfit fit` options.  Table I first (and what
# Figs. 2-4 need), then Table III, then Table II.
experiments() {
  echo "kirszbraun --method kirszbraun"
  echo "p1_sandwich --method p1 --layer sandwich --seed 0"
  echo "mlp --method mse --seed 0"
  echo "mlp_relu --method mse --activation relu --seed 0"
  for rho in 0.1 0.05 0; do
    echo "p2_sandwich_$rho --method p2 --rho $rho --layer sandwich --seed 0"
    echo "p3_sandwich_$rho --method p3 --rho $rho --layer sandwich --seed 0"
  done
  for layer in orthogonal spectral; do
    echo "p1_$layer --method p1 --layer $layer --seed 0"
    echo "p2_${layer}_0.1 --method p2 --rho 0.1 --layer $layer --seed 0"
    echo "p3_${layer}_0.1 --method p3 --rho 0.1 --layer $layer --seed 0"
  done
  for wd in 0.001 0.005 0.01 0.05 0.1 0.5 1.0 5.0; do
    echo "mlp_wd_$wd --method mse --weight-decay $wd --seed 0"
  done
}

records="$(dirname "${RESULTS:-$here/RESULTS.md}")/results"  # report.sh's records of earlier runs

fit() {  # fit NAME OPTION...: skip a finished or recorded fit; record the wall time of a new one
  local name="$1"; shift
  [ -f "$name.h5" ] && return 0
  if [ -f "$records/$name.json" ] && [ -z "${FULL_REFIT:-}" ]; then
    echo "== $name: recorded by an earlier run (FULL_REFIT=1 fits it again)"
    return 0
  fi
  local extra="${FIT_EXTRA:-}" t0
  [ "$name" = kirszbraun ] && extra=""  # the exact extension has no network options
  t0=$(date +%s)
  echo "== fit $name: lipfit fit data.h5 $* (log: logs/$name.log)"
  # shellcheck disable=SC2086
  lipfit fit data.h5 "$@" $extra -o "$name.h5" > "logs/$name.log" 2>&1 || return $?
  printf '%s\t%s\t%s\n' "$name" "$(( $(date +%s) - t0 ))" "$jobs" >> fit_times.tsv  # name, seconds, fits at once
  echo "== $name done in $(( $(date +%s) - t0 )) s"
}

worker() {  # take the next unclaimed experiment until none is left (claims are atomic mkdirs)
  local name args
  while read -r name args; do
    mkdir "claims/$name" 2>/dev/null || continue
    # shellcheck disable=SC2086
    fit "$name" $args || echo "== fit $name failed (exit $?, see logs/$name.log); the report marks it not run" >&2
  done < <(experiments)
}

rm -rf claims && mkdir claims && mkdir -p logs
jobs="${FULL_JOBS:-2}"
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
for _ in $(seq "$jobs"); do worker & done
wait
rm -rf claims

bash "$here/report.sh" "$out"
