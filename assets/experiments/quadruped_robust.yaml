# quadruped.yaml beyond the paper: each genome's fitness is the mean velocity of 4 perturbed trials
# (docs/experiments.md, "Robust evaluation (beyond the paper)"): the robot turned by an initial yaw,
# the shell and tyre frictions and the servo's gains each scaled, the 4 environments drawn from the seed
# and shared by every genome of every run. 4x the evaluations of quadruped.yaml.
# Run it with: python -m fgrn_warp evolve quadruped_robust
format: fgrn-experiment/1
name: quadruped_robust
robot: quadruped            # a robot of data/atron/robots.json (docs/atron.md §5)
seed: 1              # run i draws from SeedSequence(seed, spawn_key=(i,))
runs: 10             # independent runs, evaluated together in one batch
device: null         # Warp device (cpu, cuda:0); null = Warp's default
failed_modules: []   # modules disabled for the whole run (docs/atron.md §6)
ga:                  # docs/experiments.md: steady-state GA with lifespan limits
  population: 20     # P
  children: 16       # K per generation
  generations: 50    # generation 0 is the initial population: 20 + 49 x 16 = 804 evaluations
  crossover_rate: 0.4
  mutation_rate: 0.01
  parent_fraction: 0.4
  parent_from_all_rate: 0.01
  lifespan: 10
genome:
  environmental_genes: 9   # at birth (Table 1)
sensors:             # what the cells sense besides their connectors (docs/model.md §6)
  tilt: off              # input 9, each module's tilt at assembly: off | initial
fgrn:                # the FGRN rules that are options (docs/model.md; chosen in docs/options.md)
  behavioural_ct_check: false   # a behavioural gene is active whenever it binds (first rules: true)
  command_threshold: 0          # θ: |o|/200 above it turns the module (first rules: 1/3; docs/options.md)
trial:               # docs/atron.md §4
  settle_s: 1.0
  control_period_s: 1.5
  decisions: 34      # at t = 0, 1.5, ..., 49.5 s
  duration_s: 50.0   # velocity = distance / duration_s
simulation: {}       # passed unchanged to fgrn_warp.sim.config (its defaults when empty)
robust:              # beyond the paper: fitness = mean over K perturbed trials (default: off)
  trials: 4          # K; 1 = the paper's single unperturbed trial
  yaw_deg: 10        # initial yaw drawn in [-yaw_deg, yaw_deg] degrees
  friction: 0.10     # shell and tyre friction each scaled by a factor in [1 - f, 1 + f]
  servo_gains: 0.10  # servo_kp and servo_kd each scaled by a factor in [1 - g, 1 + g]
