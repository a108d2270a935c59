#!/usr/bin/env bash
# Every experiment of the paper's numerical example (Tables I-III, Figs. 2-4), then RESULTS.md.
# Long (hours; README gives the time measured on a 2-core CPU): the fits run as one `lipfit sweep`
# with FULL_JOBS=2 workers (one per core, one torch thread each).  Called by run.sh --full with the
# output folder; $FIT_EXTRA (set by run.sh --quick) is added to every network fit.
# A fit whose model file or record exists is skipped (FULL_REFIT=1 refits recorded ones), so an
# interrupted run continues where it stopped, even from a fresh clone; the report step
# (report.sh) records each finished model and marks the others "not run".
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="$1"
preset="$(cd "$here/../presets" && pwd)/mlp-paper.yaml"
cd "$out"

# One experiment per line: model name, then its `lipfit fit` options.  Table I first (and what
# Figs. 2-4 need), then Table III, then Table II (tanh, then ReLU).
# The lists come from make_results.py (page_rows.py), the page's one source: Table II's weight
# decays (PAPER_T2), the paper-like setups' decays on the further runs (PAPER_LIKE_DECAYS), the
# data seeds of the further draws (DRAWS) and the further network seeds (NET_SEEDS).
listed() { python "$here/make_results.py" names "$1" | tr '\n' ' '; }
decays="$(listed decays)"
paper_like_decays="$(listed paper-like-decays)"
draws="$(listed draws)"
net_seeds="$(listed net-seeds)"
experiments() {
  echo "kirszbraun --method kirszbraun"
  echo "p1_sandwich --method p1 --layer sandwich --seed 0"
  echo "mlp --method mse --seed 0"
  echo "mlp_relu --method mse --activation relu --seed 0"
  # the paper-like MLP setup (examples/presets/mlp-paper.yaml: Adam only, float32, to MSE 1e-9)
  echo "mlp_paper --method mse --config $preset --seed 0"
  echo "mlp_paper_relu --method mse --config $preset --activation relu --seed 0"
  for rho in 0.1 0.05 0; do
    echo "p2_sandwich_$rho --method p2 --rho $rho --layer sandwich --seed 0"
    echo "p3_sandwich_$rho --method p3 --rho $rho --layer sandwich --seed 0"
  done
  for layer in orthogonal spectral; do
    echo "p1_$layer --method p1 --layer $layer --seed 0"
    echo "p2_${layer}_0.1 --method p2 --rho 0.1 --layer $layer --seed 0"
    echo "p3_${layer}_0.1 --method p3 --rho 0.1 --layer $layer --seed 0"
  done
  for wd in $decays; do
    echo "mlp_wd_$wd --method mse --weight-decay $wd --seed 0"
  done
  # the rows the page's comparisons rest on, on two more draws of the paper's recipe (data seeds 2
  # and 3; seed 1 is the test set) with network seed 0, and on draw 0 with network seed 1
  # (make_results.py's DRAWN, DRAWS and NET_SEEDS): the headline rows, then Table III's other layers
  for k in $draws; do
    echo "kirszbraun_data$k --method kirszbraun --data data$k.h5"
  done
  replicate p1_sandwich --method p1 --layer sandwich
  replicate p3_sandwich_0.1 --method p3 --rho 0.1 --layer sandwich
  replicate p2_sandwich_0.1 --method p2 --rho 0.1 --layer sandwich
  replicate mlp --method mse
  replicate mlp_paper --method mse --config "$preset"
  for layer in orthogonal spectral; do
    replicate "p1_$layer" --method p1 --layer "$layer"
    replicate "p2_${layer}_0.1" --method p2 --rho 0.1 --layer "$layer"
    replicate "p3_${layer}_0.1" --method p3 --rho 0.1 --layer "$layer"
  done
  # P2/P3 at rho = 0 with three times the main phase's budget: do their worst residuals still fall?
  echo "p3_sandwich_0_long --method p3 --rho 0 --layer sandwich --seed 0 --config $here/long_p3.yaml"
  echo "p2_sandwich_0_long --method p2 --rho 0 --layer sandwich --seed 0 --config $here/long_p2.yaml"
  # Table II with the paper-like setup, then both setups with ReLU
  for wd in $decays; do
    echo "mlp_paper_wd_$wd --method mse --config $preset --weight-decay $wd --seed 0"
  done
  for wd in $decays; do
    echo "mlp_wd_relu_$wd --method mse --activation relu --weight-decay $wd --seed 0"
    echo "mlp_paper_wd_relu_$wd --method mse --config $preset --activation relu --weight-decay $wd --seed 0"
  done
  # Table II on the further draws and network seeds: lipfit's setup (minutes a fit) at every decay,
  # then the paper-like one (10-40 minutes a fit) at the three decays the claims read
  for wd in $decays; do
    replicate "mlp_wd_$wd" --method mse --weight-decay "$wd"
    replicate "mlp_wd_relu_$wd" --method mse --activation relu --weight-decay "$wd"
  done
  for wd in $paper_like_decays; do
    replicate "mlp_paper_wd_$wd" --method mse --config "$preset" --weight-decay "$wd"
    replicate "mlp_paper_wd_relu_$wd" --method mse --config "$preset" --activation relu --weight-decay "$wd"
  done
}
replicate() {  # replicate NAME OPTIONS...: NAME's fit on each further draw and with each further network seed
  local name="$1"
  shift
  for k in $draws; do
    echo "${name}_data$k $* --seed 0 --data data$k.h5"
  done
  for s in $net_seeds; do
    echo "${name}_seed$s $* --seed $s"
  done
}

records="$(dirname "${RESULTS:-$here/RESULTS.md}")/results"  # report.sh's records of earlier runs
for k in $draws; do  # the further draws of the training data (data.h5, seed 0, is run.sh's)
  [ -f "data$k.h5" ] || lipfit sample --domain "$here/../box.yaml" --grid 3 --n 500 --seed "$k" -o "data$k.h5"
done

# The experiments not fitted yet (no model file, no record of an earlier run) become the runs of
# one `lipfit sweep`: a Dask LocalCluster of FULL_JOBS single-threaded workers, resumable (a
# killed run continues where it stopped), each failure recorded while the other fits go on.
todo=()
while read -r name args; do
  [ -f "$name.h5" ] && continue
  if [ -f "$records/$name.json" ] && [ -z "${FULL_REFIT:-}" ]; then
    echo "== $name: recorded by an earlier run (FULL_REFIT=1 fits it again)"
    continue
  fi
  todo+=("$name $args")
done < <(experiments)
jobs="${FULL_JOBS:-2}"
if [ "${#todo[@]}" -gt 0 ]; then
  printf '%s\n' "${todo[@]}" | python "$here/sweep_io.py" spec data.h5 test.h5 > sweep.yaml
  echo "== lipfit sweep: ${#todo[@]} fits on $jobs workers (records: sweep/records, table: sweep_table.txt)"
  lipfit sweep sweep.yaml -o sweep --workers "$jobs" > sweep_table.txt \
    || echo "== some fits failed (see sweep_table.txt); the report marks them not run" >&2
  python "$here/sweep_io.py" collect sweep . "$jobs"
fi

bash "$here/report.sh" "$out"
