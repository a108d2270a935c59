# Short P1 settings for `make demo` (the defaults are warm_steps 2000, outer 15, polish 300): the
# pipeline's stages and outputs in about a minute of fitting; the figures of a full fit are in
# RESULTS.md.
warm_steps: 200
outer: 1
polish: 10
