"""The FGRN rules that are options (docs/model.md, "Options"): one small value type.

Two steps of the developmental cycle are settings of an experiment, not of a genome:

- `behavioural_ct_check` (step 7): with it false a behavioural gene is active whenever
  its promoter binds and sets `o_b = s·(C̄ − CT)`, which is negative where `C̄ < CT`, so
  one gene can drive cells with different cytoplasms in opposite senses; with it true
  (the model's first version) it also needs `C̄ ≥ CT`, like a regulatory gene.
- `command_threshold` θ (step 9): `u = o/200` turns right above θ, left below −θ.

`FIRST_RULES` are the model's first version; a run folder written before the options
existed was evolved under them. `FgrnOptions()` are the project's defaults, chosen by
the measurement in docs/options.md.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from fgrn_warp.errors import ConfigError
from fgrn_warp.fields import check_fields


@dataclass(frozen=True)
class FgrnOptions:
    behavioural_ct_check: bool = False
    command_threshold: float = field(default=0.0, metadata={"ge": 0.0, "lt": 1.0})

    def __post_init__(self):  # FgrnOptions(...) is checked as an `fgrn:` section is
        given = {"behavioural_ct_check": self.behavioural_ct_check, "command_threshold": self.command_threshold}
        values = check_fields(FgrnOptions, given, "", section="fgrn")
        object.__setattr__(self, "command_threshold", values["command_threshold"])

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data, source: str = "", error: type[Exception] = ConfigError) -> FgrnOptions:
        """An `fgrn:` mapping; a missing key takes the project default. An unknown field
        or a bad value is an `error` naming the field (`fgrn.command_threshold`), after
        `source` where given."""
        return cls(**check_fields(cls, data, source, section="fgrn", error=error))

    def short(self) -> str:
        """A few characters for table cells: `gate off, θ 0.05`."""
        return f"gate {'on' if self.behavioural_ct_check else 'off'}, θ {self.command_threshold:.3g}"

    def describe(self) -> str:
        """One line for logs and summaries."""
        check = "on" if self.behavioural_ct_check else "off"
        return f"behavioural C̄ ≥ CT gate {check}, command threshold {self.command_threshold:g}"


# The model's first version (and the rules of every run folder without an `fgrn:` section).
FIRST_RULES = FgrnOptions(behavioural_ct_check=True, command_threshold=1.0 / 3.0)


def options_of_record(data, source: str = "", error: type[Exception] = ConfigError) -> FgrnOptions:
    """The options a stored config or champion was made under: its `fgrn` mapping, or
    the first rules where it has none (it was made before the options existed). A bad
    mapping is an `error` naming `source` and the field."""
    if data is None:
        return FIRST_RULES
    return FgrnOptions.from_dict(data, source, error)
