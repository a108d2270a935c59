# Short P3 / MLP settings for `make demo` (with --steps 200 and 6x64 networks): a brief L-BFGS
# polish after the Adam steps.
polish: 5
