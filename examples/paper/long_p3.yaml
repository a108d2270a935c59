# P3 with three times its main phase: 6,000 Adam steps instead of 2,000 (the polish unchanged).
# full.sh's p3_sandwich_0_long: does the worst residual at rho = 0 still fall with more steps?
inner: 6000
