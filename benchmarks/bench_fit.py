"""Default P1 fit (Sandwich, 6x128) of the paper's example, with the quality figures of the issue.

Usage: python bench_fit.py [method] [layer] [extra options as JSON]
"""

import json
import sys
import time

import numpy as np

from _common import paper_data, set_threads
from lipfit.backend import load_predictor
from lipfit.fitting import fit

set_threads()
method = sys.argv[1] if len(sys.argv) > 1 else "p1"
layer = sys.argv[2] if len(sys.argv) > 2 else "sandwich"
extra = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
ds = paper_data()
test = paper_data(10_000, None, seed=1)
opts = {"seed": 0, **extra}
if method != "mse":
    opts["layer"] = layer
t = time.perf_counter()
rec = fit(ds, method, options=opts)
wall = time.perf_counter() - t
pred = load_predictor(rec)
tr = np.linalg.norm(pred.predict(ds.x) - ds.y, axis=1)
te = np.linalg.norm(pred.predict(test.x) - test.y, axis=1)
cert = pred.certified_lipschitz
print(json.dumps({
    "method": method, "layer": None if method == "mse" else layer, "options": opts,
    "wall_s": round(wall, 1), "L_data": ds.lipschitz_data,
    "train_mse": float((tr**2).mean()), "train_max": float(tr.max()),
    "test_mse": float((te**2).mean()), "test_max": float(te.max()),
    "certified": cert, "certified_over_L_data": None if cert is None else cert / ds.lipschitz_data,
}, indent=1))
