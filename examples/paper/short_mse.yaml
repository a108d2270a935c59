# Short P3 / MLP settings for `make demo` (with --steps 300): a brief L-BFGS polish after the Adam
# steps.
polish: 10
