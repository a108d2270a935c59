# Short P3 / MLP settings for the README's demo: a brief L-BFGS polish after the Adam steps.
polish: 40
