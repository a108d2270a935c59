"""One training step (forward + backward + Adam) of the 6x128 LipNet on 527 points, float64."""

import time

import numpy as np
import torch

from _common import THREADS, set_threads
from lipfit_lipnet.layers import LAYERS
from lipfit_lipnet.network import LipNet, MLPNet, NetConfig

set_threads()
torch.manual_seed(0)
x = torch.randn(527, 3, dtype=torch.float64)
y = torch.randn(527, 3, dtype=torch.float64)


def time_step(net, reps=30):
    opt = torch.optim.Adam(net.parameters(), 1e-3)

    def step():
        opt.zero_grad()
        ((net(x) - y) ** 2).mean().backward()
        opt.step()

    for _ in range(5):
        step()
    t = time.perf_counter()
    for _ in range(reps):
        step()
    return (time.perf_counter() - t) / reps


print(f"torch {torch.__version__}, {THREADS} thread(s), float64, batch 527, 6 hidden layers of 128")
for name in LAYERS:
    net = LipNet(NetConfig(3, 3, name, 128, 6, "relu", True), 4.0, np.zeros(3), np.zeros(3)).double()
    print(f"  {name:10s} {1e3 * time_step(net):6.1f} ms/step")
mlp = MLPNet(NetConfig(3, 3, "dense", 128, 6, "relu", False), np.zeros(3), np.zeros(3)).double()
print(f"  {'mlp':10s} {1e3 * time_step(mlp):6.1f} ms/step")
