"""The one place an evaluator is built: `make_evaluator(spec or config, workers)`.

evolve, resume, ablate, failure, champion and replay all call it. It builds the
episode evaluator of `fgrn_warp.sim.episode` in this process (so a bad robot, trial
or simulation setting is reported here, before any worker starts or anything is
written), and, for more than one worker, wraps it in a process pool or a Ray cluster
(`fgrn_warp.workers`).
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace

from fgrn_warp.errors import ConfigError
from fgrn_warp.evaluation import EvaluatorSpec, default_workers, parse_workers


def close_evaluators(evaluators) -> None:
    """Stop the worker processes of `evaluators` that have any (`close()`), at once."""
    for evaluator in evaluators:
        close = getattr(evaluator, "close", None)
        if close is not None:
            close()


def card_workers(workers, device: str | None, runs: int = 1, worlds_per_run: int = 0) -> list[str] | None:
    """The card of each GPU worker that `workers` (parsed: an integer, 'gpus', …) asks
    for on `device` (None: cuda where a card is visible, else cpu), or None where the
    evaluation stays in this process or goes to CPU workers or Ray.

    `--device cuda` with N > 1 workers: worker i on cuda:(i mod the visible cards);
    'gpus': one worker a visible card; an explicit card (`cuda:1`): every worker on it.
    Bad input is a ConfigError naming the flag, raised before anything starts: 'gpus'
    off CUDA, CUDA without a visible card, a card that is not there, and more workers on
    a card than its free memory holds (`fgrn_warp.devices.check_card_memory`, each
    worker holding its share of `runs` runs of `worlds_per_run` worlds)."""
    from fgrn_warp import devices as D

    if device is None:
        device = "cuda" if D.visible_cards() else "cpu"
    device = str(device)
    on_cuda = device.startswith("cuda")
    if workers == "gpus" and not on_cuda:
        raise ConfigError(
            f"--workers gpus: the device is {device}, and one worker per card needs --device cuda; "
            "on a CPU give --workers N"
        )
    if not on_cuda or not (workers == "gpus" or (isinstance(workers, int) and workers > 1)):
        return None
    cards = D.visible_cards()
    if cards == 0:
        raise ConfigError(
            f"--device {device}: no CUDA card is visible (no driver, or CUDA_VISIBLE_DEVICES hides them all); "
            "use --device cpu"
        )
    if device == "cuda":
        count = cards if workers == "gpus" else workers
        devices = [D.card_of_worker(i, cards) for i in range(count)]
    else:
        ordinal = device.partition(":")[2]
        if not ordinal.isdigit() or int(ordinal) >= cards:
            raise ConfigError(f"--device {device}: {cards} cards are visible, cuda:0..cuda:{cards - 1}")
        devices = [device] * (1 if workers == "gpus" else workers)
    if len(devices) == 1:
        return None
    worlds = math.ceil(runs / len(devices)) * worlds_per_run
    D.check_card_memory(devices, worlds, flag=f"--workers {workers}")
    return devices


def make_evaluator(source, workers=None, device: str | None = None):
    """An `Evaluator` (fgrn_warp.evaluation) for `source`: an `EvaluatorSpec` or an
    experiment config (`fgrn_warp.config.ExperimentConfig`), over `workers`
    processes (default: the config's `evaluation.workers`; else one per core on a CPU
    and 1 on a GPU, and 1 with the threaded MuJoCo C batch backend), 'gpus' (one worker
    per visible card), or 'ray' / 'ray://HOST:PORT' (on CUDA one Ray actor per GPU).
    `device` overrides the source's. On CUDA, N > 1 workers are GPU workers on the
    cards (`card_workers`, `fgrn_warp.workers.CardEvaluator`), shared by every
    evaluator of the command.

    With the threaded backend each evaluator steps its robots on `threads` native
    threads (the spec's `threads`, the config's `evaluation.threads`); by default the
    machine's cores shared out over the worker processes on it (cores // workers, at
    least 1), so that workers × threads never exceeds the cores; a Ray task reserves
    its threads as CPUs of its node (`fgrn_warp.workers.RayEvaluator`)."""
    from fgrn_warp import workers as W

    runs, worlds_per_run = 1, 0
    if isinstance(source, EvaluatorSpec):
        spec = source if device is None else replace(source, device=device)
    else:
        spec = EvaluatorSpec.of_config(source, device=device)
        if workers is None:
            workers = source.evaluation.workers
        # A worker keeps an episode for each batch size: P genomes a run, then K.
        runs, worlds_per_run = source.runs, source.ga.population + source.ga.children
    chosen = parse_workers(workers)
    cards = card_workers(chosen, spec.device, runs, worlds_per_run)  # bad input: before anything starts
    from fgrn_warp.sim.robust import evaluator_of_spec  # the physics, loaded when an evaluator is made

    local = evaluator_of_spec(spec)
    if cards is not None:
        pool = W.card_pool(cards)
        return W.CardEvaluator(
            spec, pool, runs, device_name=local.device_name, backend_name=local.backend_name, local=local
        )
    if chosen == "gpus":  # one visible card, or an explicit one: this process evaluates on it
        chosen = 1
    if isinstance(chosen, str) and local.device.startswith("cuda"):
        address = None if chosen == "ray" else chosen
        spec = replace(spec, device=local.device)
        return W.CardEvaluator(
            spec,
            W.ray_cards(address),
            runs,
            device_name=local.device_name,
            backend_name=local.backend_name,
            local=local,
        )
    if chosen is None:
        chosen = 1 if local.threaded else default_workers(local.device)
    # A config's largest batch: generation 0, P genomes a run.
    chosen, note = useful_workers(
        chosen, default_workers(local.device), runs * source.ga.population if worlds_per_run else 0
    )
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
    pool = W.PoolEvaluator(spec, chosen, device_name=local.device_name, backend_name=local.backend_name, local=local)
    pool.note = note
    return pool


def useful_workers(chosen, cores: int, largest_batch: int = 0) -> tuple[object, str | None]:
    """`chosen` CPU worker processes, at most one per core and one per genome of the
    largest batch (0: not known), and the note that says so where that is fewer (the
    run's session records it, and the command prints it): a process beyond those would
    wait for a core, or get no genome."""
    useful = min(cores, largest_batch or cores)
    if not isinstance(chosen, int) or chosen <= useful:
        return chosen, None
    batch = f" and one per genome of the largest batch ({largest_batch})" if largest_batch else ""
    note = f"--workers {chosen}: {useful} worker processes run, one per core ({cores}){batch}"
    print(f"note: {note}", file=sys.stderr)
    return useful, note


def record_trials(spec: EvaluatorSpec, genomes):
    """The whole record of one batch of `genomes` in this process
    (`fgrn_warp.sim.episode.EpisodeResult`: commands, outputs, what each cell sensed,
    COM and hinge angles per decision), for analyses that read the traces."""
    from fgrn_warp.sim.episode import EpisodeEvaluator

    evaluator = EpisodeEvaluator.from_spec(spec)
    return evaluator.run(list(genomes)), str(evaluator.device_name)
