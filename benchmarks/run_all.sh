#!/usr/bin/env bash
# Run every benchmark, one at a time (torch processes must not share the 2 cores).
set -euo pipefail
cd "$(dirname "$0")"
python -c 'import _common; print("machine:", _common.cpu_description())'
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
for b in bench_cli.py bench_allocator.py bench_lipdata.py bench_large.py bench_extension.py bench_bounds.py bench_contraction.py bench_lipnet_step.py bench_certify_simulate.py bench_fit.py bench_residual.py bench_sweep.py bench_stream.py bench_second_order.py bench_smooth.py bench_adaptive.py bench_trajectories.py bench_metrics.py; do
  echo "### $b"
  python "$b" | tee -a "$log"
done
echo
echo "### targets (each printed by its benchmark above)"
grep '^TARGET ' "$log" | sed 's/^TARGET //' || echo "(none printed)"
echo "$(grep -c '^TARGET met' "$log" || true) met, $(grep -c '^TARGET MISSED' "$log" || true) missed"
