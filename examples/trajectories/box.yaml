# The region the pendulum's measured states live in (with room to spare, so that lipfit can
# prove the true paths stay inside it between samples).
bounds:
  angle: [-3.0, 3.0]
  rate: [-2.5, 2.5]
