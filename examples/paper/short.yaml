# Short P1 settings for the README's demo: fewer iterations than the defaults.
warm_steps: 1000
optimizer: lbfgs
outer: 8
inner: 10
mu0: 100
