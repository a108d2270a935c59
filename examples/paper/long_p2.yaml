# P2 with three times its main phase: 45 augmented-Lagrangian outer iterations instead of 15
# (warm start and polish unchanged).  full.sh's p2_sandwich_0_long.
outer: 45
