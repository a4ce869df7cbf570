# Experiment 1 of Zahadat et al. (SAB 2010) for the crawler as docs/fidelity.md reads it: USSR's
# crawler with both arms down, on Newton's Featherstone solver (docs/fidelity.md, "Decision").
# The project's crawler: `make evolve ROBOT=crawler` and `fgrn-warp evolve crawler` both run it
# (a GPU makes it fast: docs/fidelity.md). Run folders made before 0.2.0 name it crawler_both_arms_down.
# The spec's crawler with fl2 up, on MuJoCo, is crawler_fl2_up.yaml.
format: fgrn-experiment/1
name: crawler
robot: crawler_both_arms_down   # docs/atron.md §5, docs/fidelity.md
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
simulation:          # passed unchanged to fgrn_warp.sim.config (docs/fidelity.md: the engine on which arms propel)
  backend: newton_featherstone
  mass_matrix_every: 5  # Featherstone's mass matrix once per 5 ms physics step: 2.6x cheaper, gaits within 1 % (docs/fidelity.md, "Cost")
  tile_gemm: true       # that mass matrix by Warp's Tile API: the committed bests within 0.11 % (docs/fidelity.md, "Cost")
