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

from dataclasses import asdict, dataclass, fields

from fgrn_warp.errors import FgrnError
from fgrn_warp.fields import is_finite_number


class FgrnOptionsError(FgrnError):
    """An `fgrn:` section with an unknown field or a value out of range."""


@dataclass(frozen=True)
class FgrnOptions:
    behavioural_ct_check: bool = False
    command_threshold: float = 0.0

    def __post_init__(self):
        if not isinstance(self.behavioural_ct_check, bool):
            raise FgrnOptionsError(
                f"field 'fgrn.behavioural_ct_check' must be true or false, got {self.behavioural_ct_check!r}"
            )
        theta = self.command_threshold
        if not is_finite_number(theta):
            raise FgrnOptionsError(f"field 'fgrn.command_threshold' must be a number in [0, 1), got {theta!r}")
        if not 0.0 <= theta < 1.0:
            raise FgrnOptionsError(f"field 'fgrn.command_threshold' must be in [0, 1), got {theta!r}")
        object.__setattr__(self, "command_threshold", float(theta))

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data, source: str | None = None) -> FgrnOptions:
        """An `fgrn:` mapping; a missing key takes the project default. Errors name the
        field, after `source` where given."""
        where = f"{source}: " if source else ""
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise FgrnOptionsError(f"{where}field 'fgrn' must be a mapping, got {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(map(str, data)) - known)
        if unknown:
            raise FgrnOptionsError(
                f"{where}unknown field(s) {', '.join(repr('fgrn.' + k) for k in unknown)}; "
                f"allowed: {', '.join(sorted(known))}"
            )
        try:
            return cls(**data)
        except FgrnOptionsError as exc:
            raise FgrnOptionsError(f"{where}{exc}") from None

    def short(self) -> str:
        """A few characters for table cells: `gate off, θ 0.05`."""
        return f"gate {'on' if self.behavioural_ct_check else 'off'}, θ {self.command_threshold:.3g}"

    def describe(self) -> str:
        """One line for logs and summaries."""
        check = "on" if self.behavioural_ct_check else "off"
        return f"behavioural C̄ ≥ CT gate {check}, command threshold {self.command_threshold:g}"


# The model's first version (and the rules of every run folder without an `fgrn:` section).
FIRST_RULES = FgrnOptions(behavioural_ct_check=True, command_threshold=1.0 / 3.0)


def options_of_record(data) -> FgrnOptions:
    """The options a stored config or champion was made under: its `fgrn` mapping, or
    the first rules where it has none (it was made before the options existed)."""
    if data is None:
        return FIRST_RULES
    return FgrnOptions.from_dict(data)
