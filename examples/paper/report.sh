#!/usr/bin/env bash
# Certify, simulate and bound whatever models of full.sh exist in OUT, then write RESULTS.md.
#   bash examples/paper/report.sh OUT
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
out="$1"
cd "$out"
present() { for f in "$@"; do [ -f "$f.h5" ] && printf '%s.h5 ' "$f"; done; return 0; }
table() {  # table NAME MODEL...: certify the models that exist into NAME.json
  local name="$1"; shift
  local files; files=$(present "$@")
  if [ -n "$files" ]; then
    # shellcheck disable=SC2086
    lipfit certify $files --test test.h5 ${CERTIFY_EXTRA:-} --json > "$name.json"
  else
    echo "[]" > "$name.json"
  fi
}
table table1 mlp p1_sandwich p2_sandwich_0.1 p2_sandwich_0.05 p2_sandwich_0 \
  p3_sandwich_0.1 p3_sandwich_0.05 p3_sandwich_0 kirszbraun
table table2 mlp_wd_0.001 mlp_wd_0.005 mlp_wd_0.01 mlp_wd_0.05 mlp_wd_0.1 mlp_wd_0.5 mlp_wd_1.0 mlp_wd_5.0
table table3 p1_sandwich p1_orthogonal p1_spectral p2_sandwich_0.1 p2_orthogonal_0.1 p2_spectral_0.1 \
  p3_sandwich_0.1 p3_orthogonal_0.1 p3_spectral_0.1

# Figs. 2-4: 500 test initial conditions over 10 s
n_sim="${SIM_N:-500}"
t_final="${T_FINAL:-10}"
mkdir -p figs
for m in p1_sandwich mlp; do
  if [ -f "$m.h5" ] && [ ! -f "sim_$m.json" ]; then
    lipfit simulate "$m.h5" --initial test.h5 --n "$n_sim" --t-final "$t_final" --plot "figs/$m" -o "traj_$m.h5" --json > "sim_$m.json.tmp"
    mv "sim_$m.json.tmp" "sim_$m.json"
  fi
done
if [ -f p1_sandwich.h5 ] && [ ! -f bound_p1.json ]; then
  lipfit bound p1_sandwich.h5 --check --json > bound_p1.json.tmp && mv bound_p1.json.tmp bound_p1.json
fi
results="${RESULTS:-$here/RESULTS.md}"
figs="$(dirname "$results")/figs"
mkdir -p "$figs"
cp figs/*.png "$figs/" 2>/dev/null || true
python "$here/make_results.py" "$out" > "$results.tmp"
mv "$results.tmp" "$results"
echo "wrote $results"
