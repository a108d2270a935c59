# A small sweep: the paper's data at a small size, three exact extensions and a short LipNet fit
# with two layers and two seeds, each certified on a test set and bounded.
#   lipfit sweep examples/sweep.yaml -o sweep_out            (a LocalCluster, one worker per core)
#   lipfit sweep --report sweep_out --markdown              (the table again, from the records)
datasets:
  paper: {sample: {domain: box.yaml, grid: 3, n: 120, seed: 0}}
grid:
  method: p1
  layer: [sandwich, orthogonal]
  seed: [0, 1]
  width: 32
  depth: 2
  steps: 300
runs:
  - {name: mcshane, method: mcshane}
  - {name: midpoint, method: midpoint}
  - {name: kirszbraun, method: kirszbraun}
certify: {test: {sample: {domain: box.yaml, n: 200, seed: 1}}, effort: quick}
bound: {}
