#!/usr/bin/env bash
# The paper's numerical example as a pipeline of lipfit commands.
#   bash examples/paper/run.sh            short version (6x64 networks; under 2 minutes on a 2-core CPU)
#   bash examples/paper/run.sh --full     every experiment of the paper, then RESULTS.md (hours)
#   add --quick to either: tiny networks and few steps (what the test suite runs; numbers meaningless)
# Outputs go to $LIPFIT_OUT (default out/paper, or out/full with --full).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
full=0
quick=0
for arg in "$@"; do
  case "$arg" in
    --full) full=1 ;;
    --quick) quick=1 ;;
    *) echo "usage: run.sh [--full] [--quick]" >&2; exit 2 ;;
  esac
done
out="${LIPFIT_OUT:-$root/out/$([ "$full" = 1 ] && echo full || echo paper)}"
mkdir -p "$out"
cd "$out"
n_test=10000  # the paper's test set (full)
[ "$full" = 1 ] || n_test=5000  # the short version tests on half as many points
if [ "$quick" = 1 ]; then
  n_test=1000
  export FIT_EXTRA="--width 8 --depth 1 --steps 20 --config $here/quick.yaml"
  export SIM_N=5 T_FINAL=1 CERTIFY_EXTRA="--effort quick"
  export THEORY_N=100,300 THEORY_NOISE_N=100,300 THEORY_LIPNET_N="" THEORY_TARGET=40 THEORY_EXPLAIN=""
fi

echo "== data: 27 grid + 500 uniform points on D, $n_test uniform test points"
lipfit sample --domain "$root/examples/box.yaml" --grid 3 --n 500 --seed 0 -o data.h5
lipfit sample --domain "$root/examples/box.yaml" --n "$n_test" --seed 1 -o test.h5

if [ "$full" = 1 ]; then
  exec bash "$here/full.sh" "$out"
fi
if [ "$quick" = 1 ]; then
  read -r -a tiny <<< "$FIT_EXTRA"
  p1_args=("${tiny[@]}"); p3_args=("${tiny[@]}"); mlp_args=("${tiny[@]}")
  settings="quick: 1x8 networks, 20 steps; numbers meaningless"
else
  settings="short: 6x64 networks, a few hundred steps; the paper's are 6x128, RESULTS.md has full fits"
  p1_args=(--width 64 --config "$here/short.yaml")
  p3_args=(--width 64 --steps 200 --config "$here/short_mse.yaml")
  mlp_args=(--width 64 --steps 200 --config "$here/short_mse.yaml")
fi
# Independent stages run in two lanes side by side, each with half the cores' torch threads (on
# 2 cores one thread each, so neither slows the other); a lane's output is printed whole, in
# order, once both lanes are done.
threads=$(( $(nproc 2>/dev/null || echo 2) / 2 ))
[ "$threads" -ge 1 ] || threads=1
side_by_side() {
  ( export OMP_NUM_THREADS=$threads; "$1" ) > lane1.log 2>&1 &
  local one=$!
  ( export OMP_NUM_THREADS=$threads; "$2" ) > lane2.log 2>&1 &
  local two=$! rc1=0 rc2=0
  if wait "$one"; then rc1=0; else rc1=$?; fi
  if wait "$two"; then rc2=0; else rc2=$?; fi
  cat lane1.log lane2.log
  rm -f lane1.log lane2.log
  [ "$rc1" = 0 ] && [ "$rc2" = 0 ]
}
fit_exact_and_p1() {
  lipfit fit data.h5 --method kirszbraun -o kirszbraun.h5
  lipfit fit data.h5 --method p1 --layer sandwich --seed 0 "${p1_args[@]}" -o p1.h5
  echo "== the P1 network plus the exact extension of its residuals: it interpolates (seconds, no refit)"
  lipfit fit p1.h5 --residual-extension -o p1_exact.h5
}
fit_p3_and_mlp() {
  lipfit fit data.h5 --method p3 --rho 0.1 --layer sandwich --seed 0 "${p3_args[@]}" -o p3.h5
  lipfit fit data.h5 --method mse --seed 0 "${mlp_args[@]}" -o mlp.h5
}
echo "== fit ($settings): exact Kirszbraun extension, LipNet P1 (Sandwich), P3 rho=0.1, MLP; two lanes of $threads thread(s)"
side_by_side fit_exact_and_p1 fit_p3_and_mlp
echo "== certify (Table I, short; the quick search for the empirical constants)"
# shellcheck disable=SC2086
lipfit certify mlp.h5 p1.h5 p3.h5 kirszbraun.h5 p1_exact.h5 --test test.h5 ${CERTIFY_EXTRA:---effort quick}
n_sim="${SIM_N:-20}"
t_final="${T_FINAL:-10}"
simulate_p1_and_bound() {
  lipfit simulate p1.h5 --initial test.h5 --n "$n_sim" --t-final "$t_final" --plot figs/p1 -o traj_p1.h5
  echo "== a-priori bound for the LipNet"
  lipfit bound p1.h5 --check
}
simulate_mlp() {
  lipfit simulate mlp.h5 --initial test.h5 --n "$n_sim" --t-final "$t_final" --plot figs/mlp -o traj_mlp.h5
}
echo "== simulate $n_sim test initial conditions for $t_final s (Figs. 2-4), beside the a-priori bound"
side_by_side simulate_p1_and_bound simulate_mlp
