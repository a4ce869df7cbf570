"""The one place an evaluator is built: `make_evaluator(spec or config, workers)`.

evolve, resume, ablate, failure, champion and replay all call it. It builds the
episode evaluator of `fgrn_warp.sim.episode` in this process (so a bad robot, trial
or simulation setting is reported here, before any worker starts or anything is
written), and, for more than one worker, wraps it in a process pool or a Ray cluster
(`fgrn_warp.workers`).
"""

from __future__ import annotations

from dataclasses import replace

from fgrn_warp.evaluation import EvaluatorSpec, default_workers, parse_workers


def close_evaluators(evaluators) -> None:
    """Stop the worker processes of `evaluators` that have any (`close()`), at once."""
    for evaluator in evaluators:
        close = getattr(evaluator, "close", None)
        if close is not None:
            close()


def make_evaluator(source, workers=None, device: str | None = None):
    """An `Evaluator` (fgrn_warp.evaluation) for `source`: an `EvaluatorSpec` or an
    experiment config (`fgrn_warp.config.ExperimentConfig`), over `workers`
    processes (default: the config's `evaluation.workers`; else one per core on a CPU
    and 1 on a GPU, and 1 with the threaded MuJoCo C batch backend), or 'ray' /
    'ray://HOST:PORT'. `device` overrides the source's.

    With the threaded backend each evaluator steps its robots on `threads` native
    threads (the spec's `threads`, the config's `evaluation.threads`); by default the
    machine's cores shared out over the worker processes on it (cores // workers, at
    least 1), so that workers × threads never exceeds the cores; a Ray task reserves
    its threads as CPUs of its node (`fgrn_warp.workers.RayEvaluator`)."""
    from fgrn_warp import workers as W
    from fgrn_warp.sim.episode import EpisodeEvaluator

    if isinstance(source, EvaluatorSpec):
        spec = source if device is None else replace(source, device=device)
    else:
        spec = EvaluatorSpec.of_config(source, device=device)
        if workers is None:
            workers = source.evaluation.workers
    local = EpisodeEvaluator.from_spec(spec)
    chosen = parse_workers(workers)
    if chosen is None:
        chosen = 1 if local.threaded else default_workers(local.device)
    if local.threaded and spec.threads is None and isinstance(chosen, int):
        spec = replace(spec, threads=max(1, default_workers(local.device) // chosen))
        local.threads = spec.threads
    if chosen == 1:
        return local
    spec = replace(spec, device=local.device)
    if isinstance(chosen, str):
        address = None if chosen == "ray" else chosen
        return W.RayEvaluator(
            spec, address, device_name=local.device_name, backend_name=local.backend_name, local=local
        )
    return W.PoolEvaluator(spec, chosen, device_name=local.device_name, backend_name=local.backend_name, local=local)


def record_trials(spec: EvaluatorSpec, genomes):
    """The whole record of one batch of `genomes` in this process
    (`fgrn_warp.sim.episode.EpisodeResult`: commands, outputs, what each cell sensed,
    COM and hinge angles per decision), for analyses that read the traces."""
    from fgrn_warp.sim.episode import EpisodeEvaluator

    evaluator = EpisodeEvaluator.from_spec(spec)
    return evaluator.run(list(genomes)), str(evaluator.device_name)
