# Tiny settings for the test suite's run of the pipelines (run.sh --quick): the commands and files
# are the paper's, the numbers mean nothing.
warm_steps: 10
outer: 2
inner: 2
polish: 2
