#!/usr/bin/env bash
# Every experiment of the paper's numerical example (Tables I-III, Figs. 2-4), then RESULTS.md.
# Long: about 2-3 hours on a 2-core CPU.  Called by run.sh --full with the output folder.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="$1"
cd "$out"
start=$(date +%s)
fit() { local name="$1"; shift; [ -f "$name.h5" ] || lipfit fit data.h5 --seed 0 "$@" -o "$name.h5"; }

# Table I and III: LipNet P1/P2/P3 x layers; P2/P3 with rho = 0.1, 0.05, 0 (Sandwich)
for layer in sandwich orthogonal spectral; do
  fit "p1_$layer" --method p1 --layer "$layer"
  fit "p2_${layer}_0.1" --method p2 --rho 0.1 --layer "$layer"
  fit "p3_${layer}_0.1" --method p3 --rho 0.1 --layer "$layer"
done
for rho in 0.05 0; do
  fit "p2_sandwich_$rho" --method p2 --rho "$rho" --layer sandwich
  fit "p3_sandwich_$rho" --method p3 --rho "$rho" --layer sandwich
done
# the plain MLP (Table I) and its weight-decay sweep (Table II)
fit mlp --method mse
for wd in 0.001 0.005 0.01 0.05 0.1 0.5 1.0 5.0; do fit "mlp_wd_$wd" --method mse --weight-decay "$wd"; done
# the exact extension as an extra row
fit kirszbraun --method kirszbraun

lipfit certify mlp.h5 p1_sandwich.h5 p2_sandwich_0.1.h5 p2_sandwich_0.05.h5 p2_sandwich_0.h5 \
  p3_sandwich_0.1.h5 p3_sandwich_0.05.h5 p3_sandwich_0.h5 kirszbraun.h5 --test test.h5 --json > table1.json
lipfit certify mlp_wd_*.h5 --test test.h5 --json > table2.json
lipfit certify p1_sandwich.h5 p1_orthogonal.h5 p1_spectral.h5 p2_sandwich_0.1.h5 p2_orthogonal_0.1.h5 \
  p2_spectral_0.1.h5 p3_sandwich_0.1.h5 p3_orthogonal_0.1.h5 p3_spectral_0.1.h5 --test test.h5 --json > table3.json

# Figs. 2-4: 500 test initial conditions, 10 s
lipfit simulate p1_sandwich.h5 --initial test.h5 --n 500 --t-final 10 --plot figs/p1 -o traj_p1.h5 --json > sim_p1.json
lipfit simulate mlp.h5 --initial test.h5 --n 500 --t-final 10 --plot figs/mlp -o traj_mlp.h5 --json > sim_mlp.json
lipfit bound p1_sandwich.h5 --check --json > bound_p1.json

python "$here/make_results.py" "$out" "$(( $(date +%s) - start ))" > "$here/RESULTS.md"
echo "wrote $here/RESULTS.md"
