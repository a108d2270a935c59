"""One training step (forward + backward + Adam) of the 6x128 LipNet on 527 points, float64."""

import numpy as np
import torch
from _common import THREADS, set_threads, time_step

from lipfit_lipnet.layers import LAYERS
from lipfit_lipnet.network import LipNet, MLPNet, NetConfig

set_threads()
torch.manual_seed(0)
x = torch.randn(527, 3, dtype=torch.float64)
y = torch.randn(527, 3, dtype=torch.float64)


print(f"torch {torch.__version__}, {THREADS} thread(s), float64, batch 527, 6 hidden layers of 128")
for name in LAYERS:
    net = LipNet(NetConfig(3, 3, name, 128, 6, "relu", True), 4.0, np.zeros(3), np.zeros(3)).double()
    print(f"  {name:10s} {1e3 * time_step(net, x, y):6.1f} ms/step")
mlp = MLPNet(NetConfig(3, 3, "dense", 128, 6, "relu", False), np.zeros(3), np.zeros(3)).double()
print(f"  {'mlp':10s} {1e3 * time_step(mlp, x, y):6.1f} ms/step")
