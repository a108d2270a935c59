# The states the experiment covered: theta in [-1.5, 1.5] rad, omega in [-3, 3] rad/s.
bounds:
  theta: [-1.5, 1.5]
  omega: [-3, 3]
noise: 0.02
