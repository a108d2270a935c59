#!/usr/bin/env bash
# Your own measurements through lipfit: CSV -> dataset -> fit -> certify -> predictions with
# certified error bars.  Outputs go to $LIPFIT_OUT (default out/own-data).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
out="${LIPFIT_OUT:-$root/out/own-data}"
mkdir -p "$out"
cd "$out"
# 1. import: columns by name; the domain file gives the box and the sensor's noise bound 0.02
lipfit sample --from "$here/measurements.csv" --inputs theta,omega --outputs accel \
  --domain "$here/box.yaml" -o data.h5
# 2. fit: the exact Lipschitz-minimal (Kirszbraun) extension, certified with L = L_data
lipfit fit data.h5 --method kirszbraun -o model.h5
# 3. certify: training error and Lipschitz bounds
lipfit certify model.h5
# 4. predict with certified error bars; l_g = 9.823 is what physics says of the true field
lipfit predict model.h5 "$here/query.csv" --with-bound --lg 9.823 -o predictions.csv
cat predictions.csv
