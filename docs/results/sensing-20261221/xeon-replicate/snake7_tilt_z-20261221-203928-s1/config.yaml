# Resolved from assets/experiments/snake7_tilt_z.yaml (with overrides device=cpu, evaluation.threads=4); this file is what the run used.
format: fgrn-experiment/1
name: snake7_tilt_z
robot: snake7
seed: 1
runs: 10
device: cpu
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
  tilt: every_step
  tilt_axes:
  - z
fgrn:
  behavioural_ct_check: false
  command_threshold: 0.0
trial:
  settle_s: 1.0
  control_period_s: 1.5
  decisions: 34
  duration_s: 50.0
simulation:
  backend: mujoco_batch
evaluation:
  workers: null
  threads: 4
continue_from: null
