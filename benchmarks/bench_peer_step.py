"""Training-step time of lipfit's spectral layer beside a peer's, measured side by side.

The peer is deel-torchlip's ``SpectralLinear`` (spectral normalisation by power iteration, with
its Björck orthonormalisation switched off, ``eps_bjorck=None``), used as an installed library:
``pip install deel-torchlip`` (not a lipfit dependency; the script says so and stops without
it).  Same network shape (6 hidden layers of 128, ReLU, 3 -> 3), same 527 points, float64, Adam,
same thread count.
"""

import numpy as np
import torch
from _common import THREADS, set_threads, time_step

from lipfit_lipnet.network import LipNet, NetConfig

set_threads()
torch.manual_seed(0)
x = torch.randn(527, 3, dtype=torch.float64)
y = torch.randn(527, 3, dtype=torch.float64)


def peer_net():
    from deel.torchlip import SpectralLinear

    dims = [3] + [128] * 6
    layers = []
    for a, b in zip(dims[:-1], dims[1:]):
        layers += [SpectralLinear(a, b, eps_bjorck=None), torch.nn.ReLU()]
    layers.append(SpectralLinear(128, 3, eps_bjorck=None))
    return torch.nn.Sequential(*layers).double()


print(f"torch {torch.__version__}, {THREADS} thread(s), float64, batch 527, 6 hidden layers of 128")
ours = LipNet(NetConfig(3, 3, "spectral", 128, 6, "relu", True), 4.0, np.zeros(3), np.zeros(3)).double()
try:
    peer = peer_net()
except ImportError:
    print("deel-torchlip is not installed (pip install deel-torchlip): lipfit's figure only")
    peer = None
# alternate the two, three rounds, and keep each one's best: the figures come from one run
best = {"lipfit spectral": [], "deel-torchlip SpectralLinear": []}
for _ in range(3):
    best["lipfit spectral"].append(time_step(ours, x, y, 50))
    if peer is not None:
        best["deel-torchlip SpectralLinear"].append(time_step(peer, x, y, 50))
for name, times in best.items():
    if times:
        print(f"  {name:30s} {1e3 * min(times):6.1f} ms/step")
