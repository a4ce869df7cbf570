"""Evolution of FGRN controllers, independent of any simulator (docs/runs.md).

- `config`: experiment configs (`assets/experiments/*.yaml`), validated on load.
- `ga`: the steady-state GA with lifespan limits of docs/experiments.md.
- `evaluator`: the GA's only view of a simulator (`Evaluator`, `EvaluationResult`).
- `state`: the whole state of an evolution as one value (the checkpoint), ask/tell over it.
- `evolution`: batched runs in a run folder, exact resume.
- `cli`: the `evolve`, `resume` and `report` commands.
"""
