# Short P3 / MLP settings for `make demo` (with --steps 500): a brief L-BFGS polish after the Adam
# steps.
polish: 15
