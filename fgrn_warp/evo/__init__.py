"""Evolution of FGRN controllers, independent of any simulator (docs/runs.md).

- `config`: experiment configs (`assets/experiments/*.yaml`), validated on load.
- `ga`: the steady-state GA with lifespan limits of docs/experiments.md.
- `evaluator`: the GA's only view of a simulator (`Evaluator`, `EvaluationResult`).
- `evolution`: batched runs, run folders, checkpoints, exact resume.
- `cli`: the `evolve`, `resume` and `report` commands.
"""
