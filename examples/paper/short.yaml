# Short P1 settings for `make demo` (the defaults are warm_steps 2000, outer 15, inner 10, polish
# 300), with 6x64 networks instead of 6x128: the pipeline's stages and outputs in seconds of
# fitting; the figures of a full fit are in RESULTS.md.
warm_steps: 200
outer: 1
inner: 5
polish: 5
