"""What the Newton model of an ATRON robot is built with (`newton_model.build_model`):
the contact materials, the tyre, the hull's facets and the hinge's servo gains.

The robot's side of the physics settings, as Newton keeps `ModelBuilder.ShapeConfig`
with its builder and the solver's settings with the solver: the simulator's
`SimConfig` (which validates them, `fgrn_warp.sim.config`) makes one with
`SimConfig.robot_model()`, and nothing here knows of the simulator. Every field is
required, so the defaults live in one place, `SimConfig`."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PenaltyContact:
    """The penalty contacts of Newton's own solvers (the newton_* backends)."""

    ke: float  # N/m, normal stiffness
    kd: float  # N s/m, normal damping
    kf: float  # N s/m, the viscous slope of friction below the slip limit


@dataclass(frozen=True)
class RobotModelConfig:
    """The shapes' materials and the joints' gains of a robot's Newton model (docs/robots.md)."""

    friction: float  # hard plastic shell
    tyre_friction: float  # rubber tyre
    # How the solver combines the frictions of a contact's two shapes: the mean (Newton's
    # own solvers) or the larger (MuJoCo); `newton_model.tyre_mu` gives both the same pairs.
    mean_friction: bool
    # None: the shapes keep Newton's default stiffness and damping (MuJoCo's contacts).
    penalty: PenaltyContact | None
    contact_gap: float  # m, contacts reported before touching
    tyre: str  # "ring" (a rubber band on the north rim) or "hull" (the north hull scaled)
    tyre_width: float  # m, the ring's width along the hinge axis
    hull_rings: int  # latitude rings between the hemisphere's equator and pole
    hull_segments: int  # vertices on the equator
    servo_kp: float  # N m / rad, the hinge's position gain
    servo_kd: float  # N m s / rad, its damping
    armature: float  # kg m^2, reflected motor inertia
    yaw_deg: float  # deg, the assembled robot turned about the vertical through its centre (0: as assembled)


__all__ = ["PenaltyContact", "RobotModelConfig"]
