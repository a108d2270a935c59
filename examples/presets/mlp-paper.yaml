# The paper's MLP baseline (its Section IV) as closely as its text allows:
#   lipfit fit data.h5 --method mse --config examples/presets/mlp-paper.yaml -o mlp_paper.h5
# Stated by the paper: 6 hidden layers of width 128, supervised learning on the MSE, trained to
# a train MSE of about 1e-9 (Table I: 1.0e-9; Table II: 9.4e-10 at weight decay 0.001).
# Left open by the paper, and what this preset takes:
#   optimiser       Adam, first-order only: no L-BFGS or Levenberg-Marquardt polish (polish: 0)
#   learning rate   1e-3 (Adam's usual default), cosine decay to 1e-6 over the 100,000 steps
#                   (measured on the paper's data, seed 0, ReLU: constant 1e-3 stalled at train
#                   MSE 4.9e-4 after the 100,000 steps; the decay reached 6.2e-8)
#   precision       float32 (PyTorch's default); metrics and files are float64 afterwards
#   activation      tanh (the paper asks only for a monotone 1-Lipschitz activation; with this
#                   schedule tanh reached train MSE 5.3e-9 and Max 9.4e-4, the paper's 1e-9 and
#                   9.8e-4, where ReLU stopped at 6.2e-8 and 3.2e-3)
#   batch           the full training set at every step
#   initialisation  PyTorch's default for linear layers
#   stopping        train MSE <= 1e-9 or 100,000 steps, whichever comes first
width: 128
depth: 6
activation: tanh
outer: 1
inner: 100000
lr: 1.0e-3
lr_final: 1.0e-6
precision: float32
polish: 0
stop_mse: 1.0e-9
