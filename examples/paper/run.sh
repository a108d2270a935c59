#!/usr/bin/env bash
# The paper's numerical example as a pipeline of lipfit commands.
#   bash examples/paper/run.sh          short version (a few minutes on a 2-core CPU)
#   bash examples/paper/run.sh --full   every experiment of the paper, then RESULTS.md
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
out="${LIPFIT_OUT:-$root/out/paper}"
mkdir -p "$out"
cd "$out"
full=0
[ "${1:-}" = "--full" ] && full=1

echo "== data: 27 grid + 500 uniform points on D, 10,000 uniform test points"
lipfit sample --domain "$root/examples/box.yaml" --grid 3 --n 500 --seed 0 -o data.h5
lipfit sample --domain "$root/examples/box.yaml" --n 10000 --seed 1 -o test.h5

if [ "$full" = 0 ]; then
  echo "== fit (short settings): exact Kirszbraun extension, LipNet P1 (Sandwich), P3 rho=0.1, MLP"
  lipfit fit data.h5 --method kirszbraun -o kirszbraun.h5
  lipfit fit data.h5 --method p1 --layer sandwich --seed 0 --config "$here/short.yaml" -o p1.h5
  lipfit fit data.h5 --method p3 --rho 0.1 --layer sandwich --seed 0 --steps 1500 --config "$here/short_mse.yaml" -o p3.h5
  lipfit fit data.h5 --method mse --seed 0 --steps 1500 --config "$here/short_mse.yaml" -o mlp.h5
  echo "== certify (Table I, short)"
  lipfit certify mlp.h5 p1.h5 p3.h5 kirszbraun.h5 --test test.h5
  echo "== simulate 100 test initial conditions for 10 s (Figs. 2-4)"
  lipfit simulate p1.h5 --initial test.h5 --n 100 --t-final 10 --plot figs/p1 -o traj_p1.h5
  lipfit simulate mlp.h5 --initial test.h5 --n 100 --t-final 10 --plot figs/mlp -o traj_mlp.h5
  echo "== a-priori bound for the LipNet"
  lipfit bound p1.h5 --check
  exit 0
fi
bash "$here/full.sh" "$out"
