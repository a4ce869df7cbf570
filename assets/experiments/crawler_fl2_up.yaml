# Experiment 1 of Zahadat et al. (SAB 2010) for the spec's crawler, fl2 up, on MuJoCo (docs/experiments.md,
# Table 1), whose arms do not propel it (docs/fidelity.md); the project's crawler is crawler.yaml.
# Run it with: make evolve ROBOT=crawler_fl2_up   (or: fgrn-warp evolve crawler_fl2_up).
# Run folders made before 0.2.0 name it crawler.
format: fgrn-experiment/1
name: crawler_fl2_up
robot: crawler            # a robot of data/atron/robots.json (docs/atron.md §5)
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
  environmental_genes: 10   # at birth (Table 1)
sensors:             # what the cells sense besides their connectors (docs/model.md §6)
  tilt: initial          # input 9, each module's tilt at assembly: off | initial
fgrn:                # the FGRN rules that are options (docs/model.md; chosen in docs/options.md)
  behavioural_ct_check: false   # a behavioural gene is active whenever it binds (first rules: true)
  command_threshold: 0          # θ: |o|/200 above it turns the module (first rules: 1/3; docs/options.md)
trial:               # docs/atron.md §4
  settle_s: 1.0
  control_period_s: 1.5
  decisions: 34      # at t = 0, 1.5, ..., 49.5 s
  duration_s: 50.0   # velocity = distance / duration_s
simulation: {}       # passed unchanged to fgrn_warp.sim.config (its defaults when empty)
