# The paper's MLP baseline (its Section IV) as closely as its text allows:
#   lipfit fit data.h5 --method mse --config examples/presets/mlp-paper.yaml -o mlp_paper.h5
# Stated by the paper: 6 hidden layers of width 128, supervised learning on the MSE, trained to
# a train MSE of about 1e-9 (Table I: 1.0e-9; Table II: 9.4e-10 at weight decay 0.001).
# Left open by the paper, and what this preset takes:
#   optimiser       Adam, first-order only: no L-BFGS or Levenberg-Marquardt polish (polish: 0)
#   learning rate   1e-3, constant (Adam's usual default; no schedule: lr_final = lr)
#   precision       float32 (PyTorch's default); metrics and files are float64 afterwards
#   activation      ReLU (the paper asks only for a monotone 1-Lipschitz activation)
#   batch           the full training set at every step
#   initialisation  PyTorch's default for linear layers
#   stopping        train MSE <= 1e-9 or 100,000 steps, whichever comes first
width: 128
depth: 6
activation: relu
outer: 1
inner: 100000
lr: 1.0e-3
lr_final: 1.0e-3
precision: float32
polish: 0
stop_mse: 1.0e-9
