#!/usr/bin/env bash
# Every experiment of the paper's numerical example (Tables I-III, Figs. 2-4), then RESULTS.md.
# Long: about 5 hours on a 2-core CPU.  Called by run.sh --full with the output folder;
# $FIT_EXTRA (set by run.sh --quick) is added to every network fit.
# A fit whose file exists is skipped, so an interrupted run continues where it stopped; the
# report step (report.sh) works on whatever models exist and marks the others "not run".
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="$1"
cd "$out"
fit() {
  local name="$1"; shift
  [ -f "$name.h5" ] && return 0
  local t0; t0=$(date +%s)
  echo "== fit $name: lipfit fit data.h5 $*"
  # shellcheck disable=SC2086
  lipfit fit data.h5 "$@" ${FIT_EXTRA:-} -o "$name.h5"
  printf '%s\t%s\n' "$name" "$(( $(date +%s) - t0 ))" >> fit_times.tsv
}

# Table I first (and what Figs. 2-4 need), then Table III, then Table II.
FIT_EXTRA="" fit kirszbraun --method kirszbraun
fit p1_sandwich --method p1 --layer sandwich --seed 0
fit mlp --method mse --seed 0
for rho in 0.1 0.05 0; do
  fit "p2_sandwich_$rho" --method p2 --rho "$rho" --layer sandwich --seed 0
  fit "p3_sandwich_$rho" --method p3 --rho "$rho" --layer sandwich --seed 0
done
for layer in orthogonal spectral; do
  fit "p1_$layer" --method p1 --layer "$layer" --seed 0
  fit "p2_${layer}_0.1" --method p2 --rho 0.1 --layer "$layer" --seed 0
  fit "p3_${layer}_0.1" --method p3 --rho 0.1 --layer "$layer" --seed 0
done
for wd in 0.001 0.005 0.01 0.05 0.1 0.5 1.0 5.0; do fit "mlp_wd_$wd" --method mse --weight-decay "$wd" --seed 0; done

bash "$here/report.sh" "$out"
