# The paper's domain D = [-2, 2] x [-10, 10] x [-2, 2] and its vector field.
bounds:
  x1: [-2, 2]
  x2: [-10, 10]
  x3: [-2, 2]
generator: paper
noise: 0.0
