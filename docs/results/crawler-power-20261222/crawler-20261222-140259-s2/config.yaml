# Resolved from assets/experiments/crawler.yaml (with overrides seed=2, runs=100, device=cuda:0); this file is what the run used.
format: fgrn-experiment/1
name: crawler
robot: crawler_both_arms_down
seed: 2
runs: 100
device: cuda:0
failed_modules: []
ga:
  population: 20
  children: 16
  generations: 50
  crossover_rate: 0.4
  mutation_rate: 0.01
  parent_fraction: 0.4
  parent_from_all_rate: 0.01
  lifespan: 10
genome:
  environmental_genes: 10
  tilt_input: true
sensors:
  tilt: initial
fgrn:
  behavioural_ct_check: false
  command_threshold: 0.0
trial:
  settle_s: 1.0
  control_period_s: 1.5
  decisions: 34
  duration_s: 50.0
simulation:
  backend: newton_featherstone
  mass_matrix_every: 5
  tile_gemm: true
evaluation:
  workers: null
  threads: null
continue_from: null
fitness: velocity
