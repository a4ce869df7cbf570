"""The paper's numbers (docs/experiments.md; Zahadat et al., SAB 2010), velocities in m/s."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Table2Row:
    """One robot of Table 2: final best velocity over 10 runs, beside Christensen et al.'s learning."""

    label: str  # as the paper writes it
    learning_mean: float
    fgrn_mean: float
    fgrn_std: float


# Keyed by this project's robot names (docs/atron.md §5), in the paper's row order.
TABLE2 = {
    "quadruped": Table2Row("quadruped", 0.0208, 0.0260, 0.0011),
    "crawler": Table2Row("crawler", 0.0210, 0.0248, 0.0038),
    # The paper's crawler as docs/fidelity.md reads it (both arms down): the same row.
    "crawler_both_arms_down": Table2Row("crawler (both arms down)", 0.0210, 0.0248, 0.0038),
    "two_wheeler": Table2Row("two-wheeler", 0.0383, 0.0586, 0.0007),
}

# Table 3 (crawler, arm failure), for the failure experiment's report section.
TABLE3_BEFORE = {"all runs": 0.0248, "before failure (selected)": 0.0262, "after failure (selected)": 0.0145}
TABLE3_AFTER = {
    "after 30 more generations, broken": 0.0245,
    "same controllers, repaired": 0.0235,
    "from scratch, broken (all runs)": 0.0244,
}
