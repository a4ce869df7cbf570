# Resolved from assets/experiments/two_wheeler.yaml (with overrides runs=4, device=cpu, ga.generations=20); this file is what the run used.
format: fgrn-experiment/1
name: two_wheeler
robot: two_wheeler
seed: 1
runs: 4
device: cpu
failed_modules: []
ga:
  population: 20
  children: 16
  generations: 20
  crossover_rate: 0.4
  mutation_rate: 0.01
  parent_fraction: 0.4
  parent_from_all_rate: 0.01
  lifespan: 10
genome:
  environmental_genes: 9
  tilt_input: false
trial:
  settle_s: 1.0
  control_period_s: 1.5
  decisions: 34
  duration_s: 50.0
simulation: {}
continue_from: null
