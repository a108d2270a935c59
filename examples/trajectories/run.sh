#!/usr/bin/env bash
# Measured trajectories through lipfit: a lab's CSV -> derivative samples with proven error ->
# fit within each sample's own bound -> certify -> simulate against held-out measurements -> bound.
# Outputs go to $LIPFIT_OUT (default out/trajectories).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
out="${LIPFIT_OUT:-$root/out/trajectories}"
mkdir -p "$out"
cd "$out"
# 1. the sensor's bound is 0.002 and physics says the field is at most 1.2808-Lipschitz
lipfit sample --from-trajectories "$here/lab.csv" --trajectory run --time time \
  --noise 0.002 --lg 1.2808 --domain "$here/box.yaml" -o data.h5
lipfit info data.h5
# 2. fit within each sample's proven bound (not through the noise)
lipfit fit data.h5 --method midpoint --eps data -o model.h5
# 3. certify: training error and Lipschitz bounds
lipfit certify model.h5
# 4. run the model from each held-out trajectory's first state; compare with the measurements
lipfit simulate model.h5 --against "$here/held_out.csv" --trajectory run --time time --json \
  --plot against > against.json
# 5. the certified sup error of the learned field on the domain (l_g from step 1)
lipfit bound model.h5 --json > bound.json
python3 -c "import json; b = json.load(open('bound.json')); print('certified sup error bound', b['sup_error_bound_best'], 'certified:', b['certified'])"
