"""Champion files: one evolved genome per robot, re-evaluated on the CPU, kept in
`assets/champions/<robot>.json` as the velocity-regression reference (docs/champions.md).

- `record`: the file as typed records (`ChampionRecord`, its `Source` and its
  `Regression` section), read and checked (`load_champion`, `check_simulation`: the
  simulation's hash), written (`write_champion`);
- `making`: `make_champion(run_folders)`, the candidates of run folders re-evaluated;
- `regression`: a champion's trial (`measure_champion`), the spreads that set its
  tolerances and the comparison with the record (`compare_velocity`), what
  `tests/test_champions.py` runs;
- `cli`: the `champion` command.
"""

from fgrn_warp.champions.making import make_champion, pick_best, read_candidates
from fgrn_warp.champions.record import (
    ROBOTS,
    ChampionRecord,
    HostSpread,
    Regression,
    Source,
    champion_path,
    check_out_path,
    check_simulation,
    load_champion,
    simulation_hash,
    write_champion,
)
from fgrn_warp.champions.regression import (
    MIN_HEADING_DEG,
    MIN_TOLERANCE,
    VELOCITY_FLOORS,
    Measurement,
    compare_velocity,
    host_spread,
    measure_champion,
    record_evaluator,
    with_host_spread,
    world_spread,
)

__all__ = [
    "MIN_HEADING_DEG",
    "MIN_TOLERANCE",
    "ROBOTS",
    "VELOCITY_FLOORS",
    "ChampionRecord",
    "HostSpread",
    "Measurement",
    "Regression",
    "Source",
    "champion_path",
    "check_out_path",
    "check_simulation",
    "compare_velocity",
    "host_spread",
    "load_champion",
    "make_champion",
    "measure_champion",
    "pick_best",
    "read_candidates",
    "record_evaluator",
    "simulation_hash",
    "with_host_spread",
    "world_spread",
    "write_champion",
]
