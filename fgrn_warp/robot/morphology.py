"""ATRON robot descriptions: loading, validation and morphology analysis (docs/atron.md §1–2).

No simulator is imported here. A robot file (format in `docs/robots.md`) lists
modules with a lattice position and an orientation; everything else — which
connectors are mated, which hemispheres are welded into one rigid body, the
articulation tree and the FGRN inputs of each module — is derived from the geometry.

Bad input raises `ConfigError` at load time, naming the file, the module and the field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fgrn_warp.errors import ConfigError
from fgrn_warp.fields import check_fields, is_finite_number, shown
from fgrn_warp.files import asset_dir, asset_names, packaged_file, parse_yaml, read_text

# --- ATRON constants (docs/atron.md §1, §2) -------------------------------------------
LATTICE_PITCH = 0.08  # m, module centre = integer lattice point * pitch
MODULE_RADIUS = 0.055  # m
MODULE_MASS = 0.850  # kg, split evenly between the two hemispheres
MOTOR_MAX_SPEED = 1.047  # rad/s (360 deg in 6 s)
MOTOR_MAX_TORQUE = 3.0  # N m
TYRE_SCALE = 1.05  # a wheel's tyre radius / the module radius (ring tyre; the hull scale with tyre: hull)
CONNECTOR_U = 0.0282843  # m
CONNECTOR_H = 0.04  # m
MATE_TOLERANCE = 1e-3  # m, connectors closer than this are mated
MIN_CENTRE_DISTANCE = 0.11  # m, centres closer than this overlap
N_CONNECTORS = 8

# Connector k in the module frame; 0-3 north (z<0), 4-7 south (z>0); even = male.
CONNECTORS_MODULE_FRAME = np.array(
    [
        (CONNECTOR_U, CONNECTOR_U, -CONNECTOR_H),
        (-CONNECTOR_U, CONNECTOR_U, -CONNECTOR_H),
        (-CONNECTOR_U, -CONNECTOR_U, -CONNECTOR_H),
        (CONNECTOR_U, -CONNECTOR_U, -CONNECTOR_H),
        (CONNECTOR_U, CONNECTOR_U, CONNECTOR_H),
        (-CONNECTOR_U, CONNECTOR_U, CONNECTOR_H),
        (-CONNECTOR_U, -CONNECTOR_U, CONNECTOR_H),
        (CONNECTOR_U, -CONNECTOR_U, CONNECTOR_H),
    ],
    dtype=np.float64,
)

NORTH = 0
SOUTH = 1
HEMISPHERE_SUFFIX = ("N", "S")

ROBOTS_DIR = asset_dir("robots")  # the packaged robots (fgrn_warp.files)


def connector_is_male(k: int) -> bool:
    """Even connectors are male, odd ones female (robots.json `connector_gender`)."""
    return k % 2 == 0


def connector_hemisphere(k: int) -> int:
    """Connectors 0-3 sit on the north hemisphere, 4-7 on the south."""
    return NORTH if k < 4 else SOUTH


# --- quaternions (wxyz, NumPy) -----------------------------------------------------
def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a*b of wxyz quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quat_axis_angle(axis, angle: float) -> np.ndarray:
    """Unit wxyz quaternion rotating by `angle` about the unit `axis`."""
    axis = np.asarray(axis, dtype=np.float64)
    s = math.sin(angle / 2.0)
    return np.array([math.cos(angle / 2.0), axis[0] * s, axis[1] * s, axis[2] * s])


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """3x3 rotation matrix of a unit wxyz quaternion."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


# --- named lattice orientations ------------------------------------------------------
# A name "<axis>/<spin>" (e.g. "+x/90") is the rotation that first spins the module by
# 45 deg + spin about its own +z (so connectors point along lattice directions), then
# carries +z onto <axis> by the fixed rotation below. 6 axes x 4 spins = the 24
# lattice orientations; every lattice-aligned quaternion has exactly one name.
_AXIS_ALIGN = {
    "+z": quat_axis_angle((1, 0, 0), 0.0),
    "-z": quat_axis_angle((1, 0, 0), math.pi),
    "+x": quat_axis_angle((0, 1, 0), math.pi / 2),
    "-x": quat_axis_angle((0, 1, 0), -math.pi / 2),
    "+y": quat_axis_angle((1, 0, 0), -math.pi / 2),
    "-y": quat_axis_angle((1, 0, 0), math.pi / 2),
}
_SPINS = (0, 90, 180, 270)


def named_orientation(name: str) -> np.ndarray:
    """Quaternion (wxyz) of a named lattice orientation such as "+x/90"; KeyError if unknown."""
    axis, _, spin = name.strip().partition("/")
    spin_deg = int(spin) if spin else 0
    if axis not in _AXIS_ALIGN or spin_deg not in _SPINS:
        raise KeyError(name)
    spin_q = quat_axis_angle((0, 0, 1), math.radians(45 + spin_deg))
    q = quat_mul(_AXIS_ALIGN[axis], spin_q)
    return q / np.linalg.norm(q)


ORIENTATION_NAMES = tuple(f"{a}/{s}" for a in _AXIS_ALIGN for s in _SPINS)


def orientation_name(q: np.ndarray, tol: float = 1e-4) -> str | None:
    """The lattice orientation name of quaternion `q` (either sign), or None if not lattice-aligned."""
    q = np.asarray(q, dtype=np.float64)
    for name in ORIENTATION_NAMES:
        if abs(abs(float(np.dot(named_orientation(name), q))) - 1.0) < tol:
            return name
    return None


# --- the description ---------------------------------------------------------------
@dataclass
class ModuleSpec:
    """One module as written in a robot file (orientation resolved to a unit quaternion)."""

    name: str
    role: str
    lattice: tuple[int, int, int]
    quat_wxyz: np.ndarray  # (4,) float64, module frame -> world
    wheel: bool = False

    @property
    def centre(self) -> np.ndarray:
        """World position of the module centre (m, z-up, before placement on the ground)."""
        return np.asarray(self.lattice, dtype=np.float64) * LATTICE_PITCH


@dataclass
class RobotSpec:
    """A validated robot description: modules plus physical parameters."""

    name: str
    modules: list[ModuleSpec]
    source: str = "<dict>"
    description: str = ""
    mass: float = MODULE_MASS  # kg per module
    radius: float = MODULE_RADIUS  # m
    torque: float = MOTOR_MAX_TORQUE  # N m
    speed: float = MOTOR_MAX_SPEED  # rad/s
    tyre_scale: float = TYRE_SCALE


def _err(source: str, where: str, msg: str) -> ConfigError:
    return ConfigError(f"{source}: {where}: {msg}")


def _number(value, source, where, fieldname) -> float:
    if not is_finite_number(value):
        raise _err(source, where, f"field '{fieldname}' must be a finite number, got {shown(value)}")
    return float(value)


def _parse_orientation(value, source: str, where: str) -> np.ndarray:
    if isinstance(value, str):
        try:
            return named_orientation(value)
        except (KeyError, ValueError):
            raise _err(
                source,
                where,
                f"field 'orientation': unknown lattice orientation {shown(value)}; "
                f"use one of {', '.join(ORIENTATION_NAMES)} or a quaternion [w, x, y, z]",
            ) from None
    if not isinstance(value, (list, tuple)) or len(value) != 4:
        raise _err(
            source, where, f"field 'orientation' must be a name like '+x/90' or [w, x, y, z], got {shown(value)}"
        )
    q = np.array([_number(v, source, where, "orientation") for v in value], dtype=np.float64)
    n = float(np.linalg.norm(q))
    # 1e-3 admits quaternions printed with 6 decimals; anything further off is a typo.
    if abs(n - 1.0) > 1e-3:
        raise _err(source, where, f"field 'orientation': quaternion {list(value)} is not unit (norm {n:.6f})")
    return q / n


# ---- the file's fields (checked by fgrn_warp.fields.check_fields) -------------------------


def _not_empty(items: list) -> str | None:
    return None if items else "must not be empty"


def _module_name(name: str) -> str | None:
    if not name or any(c.isspace() for c in name) or "=" in name or "," in name:
        return "must be a non-empty string without spaces, '=' or ','"
    return None


@dataclass(frozen=True, kw_only=True)
class _RobotFile:
    name: str | None = None  # None: the file's name
    description: str = ""
    modules: list = field(metadata={"check": _not_empty})  # of module mappings (`_ModuleEntry`)
    overrides: dict | None = None  # `_Overrides`


@dataclass(frozen=True, kw_only=True)
class _ModuleEntry:
    name: str = field(metadata={"check": _module_name})
    role: str = ""
    lattice: tuple[int, int, int]
    orientation: Any  # a name like '+x/90' or a quaternion [w, x, y, z] (`_parse_orientation`)
    wheel: bool = False


_POSITIVE = {"gt": 0}


@dataclass(frozen=True)
class _Overrides:
    """The physical parameters a robot file may change (those of `RobotSpec`)."""

    mass: float = field(default=MODULE_MASS, metadata=_POSITIVE)
    radius: float = field(default=MODULE_RADIUS, metadata=_POSITIVE)
    torque: float = field(default=MOTOR_MAX_TORQUE, metadata=_POSITIVE)
    speed: float = field(default=MOTOR_MAX_SPEED, metadata=_POSITIVE)
    tyre_scale: float = field(default=TYRE_SCALE, metadata=_POSITIVE)


def robot_from_dict(data, source: str = "<dict>") -> RobotSpec:
    """Build and validate a RobotSpec from a parsed robot file; raises ConfigError."""
    robot = _RobotFile(**check_fields(_RobotFile, data, f"{source}: robot"))
    overrides = check_fields(_Overrides, robot.overrides, f"{source}: overrides")
    name = robot.name if robot.name is not None else Path(source).stem if source != "<dict>" else "robot"

    modules: list[ModuleSpec] = []
    seen: set[str] = set()
    for i, m in enumerate(robot.modules):
        where = f"module '{m['name']}'" if isinstance(m, dict) and isinstance(m.get("name"), str) else f"module #{i}"
        entry = _ModuleEntry(**check_fields(_ModuleEntry, m, f"{source}: {where}"))
        if entry.name in seen:
            raise _err(source, where, "field 'name': duplicate module name")
        seen.add(entry.name)
        q = _parse_orientation(entry.orientation, source, where)
        modules.append(
            ModuleSpec(name=entry.name, role=entry.role, lattice=entry.lattice, quat_wxyz=q, wheel=entry.wheel)
        )

    spec = RobotSpec(name=name, modules=modules, source=source, description=robot.description, **overrides)
    analyse(spec)  # geometry errors (overlap, gender, pieces, loops) surface at load time
    return spec


def resolve_robot_path(name_or_path: str | Path) -> Path:
    """A packaged robot's name (e.g. 'quadruped') or a path to a YAML file (relative to
    the current directory)."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.exists():
            raise ConfigError(f"{p}: robot file not found")
        return p
    packaged = packaged_file("robots", str(name_or_path))
    if packaged is not None:
        return packaged
    raise ConfigError(
        f"{name_or_path}: no such robot; packaged robots: {', '.join(available_robots()) or 'none'} "
        "(or give a path to a .yaml file)"
    )


def available_robots() -> list[str]:
    """Names of the packaged robot files (assets/robots)."""
    return asset_names("robots")


def load_robot(name_or_path: str | Path) -> RobotSpec:
    """Load and validate a robot file; raises ConfigError naming file, module and field."""
    path = resolve_robot_path(name_or_path)
    data = parse_yaml(read_text(path, "robot file", ConfigError), path, ConfigError)
    return robot_from_dict(data, source=str(path))


# --- analysis -----------------------------------------------------------------------
@dataclass
class Morphology:
    """Everything derived from a robot's geometry. Hemisphere h = 2*module + (0 north, 1 south)."""

    spec: RobotSpec
    module_names: list[str]
    centres: np.ndarray  # (M, 3) float64, module centres as assembled (lattice * pitch)
    quats: np.ndarray  # (M, 4) float64 wxyz, module frame -> world
    axes: np.ndarray  # (M, 3) module hinge axis in the world (north -> south)
    wheel: np.ndarray  # (M,) bool
    connector_positions: np.ndarray  # (M, 8, 3) world positions of connectors
    connections: list[tuple[str, int, str, int]]  # (mod_a, conn_a, mod_b, conn_b), a before b in file order
    mated: np.ndarray  # (M, 8) bool
    hemisphere_group: np.ndarray  # (2M,) int, rigid group of each hemisphere
    rigid_groups: list[list[str]]  # hemisphere labels like 'x1_N' per group
    # Articulation tree over rigid groups: the root group, and per module the
    # (parent group, child group) of its joint and whether the child is its south side.
    root_group: int
    joint_parent: np.ndarray  # (M,) int
    joint_child: np.ndarray  # (M,) int
    joint_child_is_south: np.ndarray  # (M,) bool
    joint_order: list[int]  # modules in tree order (parents before children)

    @property
    def n_modules(self) -> int:
        return len(self.module_names)

    @property
    def n_groups(self) -> int:
        return len(self.rigid_groups)

    def module_index(self, name: str) -> int:
        """Index of module `name`; ConfigError listing the names if unknown."""
        try:
            return self.module_names.index(name)
        except ValueError:
            raise ConfigError(
                f"{self.spec.source}: no module named {name!r}; modules: {', '.join(self.module_names)}"
            ) from None


def analyse(spec: RobotSpec) -> Morphology:
    """Derive connections, rigid groups and the articulation tree from the geometry.

    Raises ConfigError for overlapping modules, male-male / female-female contacts,
    a robot in pieces and closed kinematic loops.
    """
    src = spec.source
    names = [m.name for m in spec.modules]
    n = len(names)
    centres = np.array([m.centre for m in spec.modules]).reshape(n, 3)
    quats = np.array([m.quat_wxyz for m in spec.modules]).reshape(n, 4)
    rots = np.array([quat_to_matrix(q) for q in quats]).reshape(n, 3, 3)
    axes = rots[:, :, 2].copy()
    conn_pos = centres[:, None, :] + np.einsum("mij,kj->mki", rots, CONNECTORS_MODULE_FRAME)

    for a in range(n):
        for b in range(a + 1, n):
            d = float(np.linalg.norm(centres[a] - centres[b]))
            if d < MIN_CENTRE_DISTANCE:
                raise _err(
                    src,
                    f"module '{names[b]}'",
                    f"field 'lattice': overlaps module '{names[a]}' (centres {d:.4f} m apart, "
                    f"at least {MIN_CENTRE_DISTANCE} m needed)",
                )

    connections: list[tuple[str, int, str, int]] = []
    mated = np.zeros((n, N_CONNECTORS), dtype=bool)
    for a in range(n):
        for b in range(a + 1, n):
            dist = np.linalg.norm(conn_pos[a][:, None, :] - conn_pos[b][None, :, :], axis=-1)
            for ka, kb in zip(*np.nonzero(dist < MATE_TOLERANCE)):
                ka, kb = int(ka), int(kb)
                if connector_is_male(ka) == connector_is_male(kb):
                    kind = "male" if connector_is_male(ka) else "female"
                    raise _err(
                        src,
                        f"module '{names[b]}'",
                        f"field 'orientation': its connector {kb} meets connector {ka} of module "
                        f"'{names[a]}' {kind} on {kind}; a connection must pair a male (even) with a female (odd)",
                    )
                if mated[a, ka] or mated[b, kb]:
                    raise _err(src, f"module '{names[b]}'", f"connector {kb} meets more than one connector")
                mated[a, ka] = mated[b, kb] = True
                # Earlier module (file order) first, as in robots.json.
                connections.append((names[a], ka, names[b], kb))

    # Union-find over hemispheres: mated connectors weld their hemispheres.
    parent = list(range(2 * n))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for ma, ka, mb, kb in connections:
        ha = 2 * names.index(ma) + connector_hemisphere(ka)
        hb = 2 * names.index(mb) + connector_hemisphere(kb)
        parent[find(ha)] = find(hb)

    # Groups numbered in order of their first hemisphere, so output is stable.
    roots: dict[int, int] = {}
    hemisphere_group = np.zeros(2 * n, dtype=np.int64)
    for h in range(2 * n):
        r = find(h)
        if r not in roots:
            roots[r] = len(roots)
        hemisphere_group[h] = roots[r]
    n_groups = len(roots)
    rigid_groups: list[list[str]] = [[] for _ in range(n_groups)]
    for h in range(2 * n):
        rigid_groups[hemisphere_group[h]].append(f"{names[h // 2]}_{HEMISPHERE_SUFFIX[h % 2]}")

    for i in range(n):
        if n > 1 and not mated[i].any():
            raise _err(
                src,
                f"module '{names[i]}'",
                "is connected to nothing (the robot is in pieces); check 'lattice' and 'orientation'",
            )
        if hemisphere_group[2 * i] == hemisphere_group[2 * i + 1]:
            raise _err(
                src,
                f"module '{names[i]}'",
                "its north and south hemispheres are welded together through other modules "
                "(a closed loop); the assembly handles tree-shaped robots only",
            )

    # Articulation: groups are nodes, each module's joint an edge. A tree has
    # n_groups - 1 edges and is connected; walk it depth-first from the root group.
    adj: list[list[tuple[int, int]]] = [[] for _ in range(n_groups)]
    for i in range(n):
        gn, gs = int(hemisphere_group[2 * i]), int(hemisphere_group[2 * i + 1])
        adj[gn].append((i, gs))
        adj[gs].append((i, gn))
    # Root = the group with most hemispheres (the robot's core); ties -> lowest index.
    sizes = [len(g) for g in rigid_groups]
    root = int(max(range(n_groups), key=lambda g: (sizes[g], -g)))
    joint_parent = np.full(n, -1, dtype=np.int64)
    joint_child = np.full(n, -1, dtype=np.int64)
    child_is_south = np.zeros(n, dtype=bool)
    visited = {root}
    order: list[int] = []

    # Depth-first pre-order: MuJoCo wants joints of a subtree to follow their parent.
    def visit(g: int) -> None:
        for i, other in adj[g]:
            if joint_parent[i] >= 0:
                continue
            if other in visited:
                raise _err(
                    src,
                    f"module '{names[i]}'",
                    "closes a kinematic loop (its joint links two bodies already linked by other joints); "
                    "the assembly handles tree-shaped robots only",
                )
            visited.add(other)
            joint_parent[i] = g
            joint_child[i] = other
            child_is_south[i] = other == hemisphere_group[2 * i + 1]
            order.append(i)
            visit(other)

    visit(root)
    if len(visited) != n_groups:
        lost = sorted({names[h // 2] for h in range(2 * n) if hemisphere_group[h] not in visited})
        raise _err(src, f"module '{lost[0]}'", f"not connected to the rest of the robot (robot in pieces: {lost})")

    return Morphology(
        spec=spec,
        module_names=names,
        centres=centres,
        quats=quats,
        axes=axes,
        wheel=np.array([m.wheel for m in spec.modules], dtype=bool),
        connector_positions=conn_pos,
        connections=connections,
        mated=mated,
        hemisphere_group=hemisphere_group,
        rigid_groups=rigid_groups,
        root_group=root,
        joint_parent=joint_parent,
        joint_child=joint_child,
        joint_child_is_south=child_is_south,
        joint_order=order,
    )


# --- what the cells sense (docs/model.md §6) -------------------------------------------
CONNECTOR_INPUTS = 1 + N_CONNECTORS  # input 0 (the constant) and one per connector
TILT_AXES = ("x", "y", "z")  # the tilt inputs' axes, in this order
TILT_MODES = ("off", "initial", "every_step")
DEFAULT_TILT_AXES = {"off": (), "initial": ("z",), "every_step": TILT_AXES}
NEIGHBOUR_MODES = ("off", "output")


@dataclass(frozen=True)
class Sensing:
    """What each module's cell senses besides its connectors (docs/model.md §6).

    `tilt`: `off`; `initial`, the gravity direction in the module frame at assembly;
    `every_step`, the same measured from the physics state before every developmental
    cycle. `tilt_axes`: the components given, each g as (1 + g) / 2, inputs 9, 10, … in
    the order x, y, z. `neighbours` (`sensors.neighbours: output`): then one input per
    connector, what the module mated there last output (docs/model.md §6). An experiment
    config's `sensors` section is one (`fgrn_warp.config`); `from_dict` reads it from a
    record."""

    tilt: str = "off"
    tilt_axes: tuple[str, ...] = ()
    neighbours: bool = False

    @classmethod
    def of_tilt_input(cls, tilt_input: bool) -> Sensing:
        """The old switch (`tilt_input`): true is the crawler's one initial input, (1 − a_z)/2."""
        return cls("initial", ("z",)) if tilt_input else cls()

    @classmethod
    def from_dict(cls, data, source: str = "sensors", tilt_input: bool = False) -> Sensing:
        """The `sensors` mapping of a config or record (`tilt`, `tilt_axes`); None: the old
        switch `tilt_input`. Errors name `source` and the field (`sensors.tilt_axes`)."""
        if data is None:
            return cls.of_tilt_input(tilt_input)
        if not isinstance(data, dict):
            raise ConfigError(f"{source}: field 'sensors' must be a mapping, got {type(data).__name__}")
        unknown = sorted(set(map(str, data)) - {"tilt", "tilt_axes", "neighbours"})
        if unknown:
            raise ConfigError(
                f"{source}: unknown field(s) {', '.join(repr('sensors.' + k) for k in unknown)} in section "
                "'sensors'; allowed: neighbours, tilt, tilt_axes"
            )
        neighbours = data.get("neighbours", "off")
        if neighbours is False:
            neighbours = "off"  # YAML's bare off, as for tilt
        if neighbours not in NEIGHBOUR_MODES:
            raise ConfigError(
                f"{source}: field 'sensors.neighbours' must be one of {', '.join(map(repr, NEIGHBOUR_MODES))}, "
                f"got {shown(neighbours)}"
            )
        heard = neighbours == "output"
        tilt = data.get("tilt", "off")
        if tilt is False:
            tilt = "off"  # YAML 1.1 reads a bare `off` as false; the file means the word
        if tilt not in TILT_MODES:
            raise ConfigError(
                f"{source}: field 'sensors.tilt' must be one of {', '.join(repr(t) for t in TILT_MODES)}, "
                f"got {shown(tilt)}"
            )
        axes = data.get("tilt_axes")
        if axes is None:
            return cls(str(tilt), DEFAULT_TILT_AXES[tilt], heard)
        if tilt == "off":
            raise ConfigError(
                f"{source}: field 'sensors.tilt_axes' is given but field 'sensors.tilt' is 'off'; "
                "set sensors.tilt to initial or every_step, or leave tilt_axes out"
            )
        if isinstance(axes, str):
            axes = [axes]
        if not isinstance(axes, (list, tuple)) or not axes:
            raise ConfigError(
                f"{source}: field 'sensors.tilt_axes' must be a list of axes (x, y, z), got {shown(axes)}"
            )
        bad = [a for a in axes if a not in TILT_AXES]
        if bad:
            raise ConfigError(
                f"{source}: field 'sensors.tilt_axes': {shown(bad[0])} is not an axis; name a subset of x, y, z"
            )
        ordered = tuple(a for a in TILT_AXES if a in axes)
        if list(ordered) != list(axes):
            raise ConfigError(
                f"{source}: field 'sensors.tilt_axes' must name each axis once, in the order x, y, z "
                f"(e.g. {list(ordered)}), got {list(axes)}"
            )
        return cls(str(tilt), ordered, heard)

    def to_dict(self) -> dict:
        """The `sensors` mapping: `tilt_axes` only where it is not the mode's default,
        `neighbours` only where it is on (so every older record reads the same)."""
        data = {"tilt": self.tilt}
        if self.tilt_axes != DEFAULT_TILT_AXES[self.tilt]:
            data["tilt_axes"] = list(self.tilt_axes)
        if self.neighbours:
            data["neighbours"] = "output"
        return data

    def check(self, morph: Morphology, source: str = "sensors") -> None:
        """A ConfigError where robot `morph` cannot give what this asks for: neighbours on a
        robot whose modules are mated to none."""
        if self.neighbours and not morph.connections:
            raise ConfigError(
                f"{source}: field 'sensors.neighbours' is 'output' but robot {morph.spec.name!r} has no connections, "
                "so no module has a neighbour to hear; set sensors.neighbours to off"
            )

    @property
    def tilt_input(self) -> bool:
        """Whether the cells get any tilt input (the old switch's meaning)."""
        return self.tilt != "off"

    @property
    def legacy(self) -> bool:
        """Whether the old switch `tilt_input` says all of it (off, or initial z alone)."""
        return self == Sensing.of_tilt_input(self.tilt_input)

    @property
    def every_step(self) -> bool:
        """Whether the tilt inputs are measured before every developmental cycle."""
        return self.tilt == "every_step"

    @property
    def axis_indices(self) -> tuple[int, ...]:
        return tuple(TILT_AXES.index(a) for a in self.tilt_axes)

    @property
    def neighbour_column(self) -> int:
        """The first neighbour input (after the tilt inputs)."""
        return CONNECTOR_INPUTS + len(self.tilt_axes)

    @property
    def inputs(self) -> int:
        """Inputs per cell: the constant, the 8 connectors, the tilt inputs, then one per
        connector from the neighbours."""
        return self.neighbour_column + (N_CONNECTORS if self.neighbours else 0)

    def describe(self) -> str:
        """In words, e.g. "tilt every_step (x, y, z)"."""
        words = f"tilt {self.tilt} ({', '.join(self.tilt_axes)})" if self.tilt_input else "tilt off"
        return words + (", neighbours' outputs" if self.neighbours else "")

    def input_names(self) -> list[str]:
        """One short name per input, for traces: const, conn0..conn7, tilt_x…"""
        names = ["const"] + [f"conn{k}" for k in range(N_CONNECTORS)] + [f"tilt_{a}" for a in self.tilt_axes]
        return names + ([f"heard{k}" for k in range(N_CONNECTORS)] if self.neighbours else [])


def module_inputs(morph: Morphology, sensing: Sensing | bool) -> np.ndarray:
    """FGRN inputs per module (docs/model.md §6), float32 (M, `sensing.inputs`).

    input 0 = 1; inputs 1..8 = connector 0..7 mated; then one per tilt axis, (1 + g)/2
    with g the gravity direction's component in the module frame at assembly: for z that
    is (1 - a_z)/2, a_z the world-z component of the module axis (north -> south). With
    `every_step` these are the values the episode overwrites before every tick; the
    neighbour inputs are 0 here (the episode writes them before every tick). A bool is
    the old switch (`Sensing.of_tilt_input`)."""
    if isinstance(sensing, bool):
        sensing = Sensing.of_tilt_input(sensing)
    m = morph.n_modules
    out = np.zeros((m, sensing.inputs), dtype=np.float32)
    out[:, 0] = 1.0
    out[:, 1:CONNECTOR_INPUTS] = morph.mated.astype(np.float32)
    rots = np.array([quat_to_matrix(q) for q in morph.quats]).reshape(m, 3, 3)
    for k, axis in enumerate(sensing.axis_indices):
        # g = R^T (0, 0, -1): its component a is -R[2, a]; for z the module axis' a_z.
        world_z = morph.axes[:, 2] if axis == 2 else rots[:, 2, axis]
        out[:, CONNECTOR_INPUTS + k] = (1.0 - world_z) / 2.0
    return out


def neighbour_table(morph: Morphology) -> np.ndarray:
    """int32 (M, 8): the module mated at each connector of each module, -1 where none is
    (docs/model.md §6, the neighbour inputs)."""
    table = np.full((morph.n_modules, N_CONNECTORS), -1, dtype=np.int32)
    for ma, ka, mb, kb in morph.connections:
        a, b = morph.module_names.index(ma), morph.module_names.index(mb)
        table[a, ka], table[b, kb] = b, a
    return table


def describe(morph: Morphology, tilt: bool = False) -> str:
    """Human-readable summary: modules, connections, rigid groups, features."""
    lines = [f"robot {morph.spec.name}  ({morph.spec.source})", f"{morph.n_modules} modules:"]
    feats = module_inputs(morph, True)
    for i, m in enumerate(morph.spec.modules):
        ax = morph.axes[i]
        oname = orientation_name(m.quat_wxyz) or "quat " + str(np.round(m.quat_wxyz, 6).tolist())
        mated = [k for k in range(N_CONNECTORS) if morph.mated[i, k]]
        lines.append(
            f"  {m.name:<10} role={m.role or '-':<24} lattice={list(m.lattice)} orientation={oname} "
            f"axis=({ax[0]:+.2f},{ax[1]:+.2f},{ax[2]:+.2f}){' wheel' if m.wheel else ''}"
        )
        row = " ".join(f"{v:g}" for v in feats[i, : 10 if tilt else 9])
        lines.append(f"  {'':<10} mated={mated} inputs=[{row}]" + ("" if tilt else f" (tilt {feats[i, 9]:g})"))
    lines.append("connections (module:connector, even = male):")
    for ma, ka, mb, kb in morph.connections:
        lines.append(f"  {ma}:{ka} - {mb}:{kb}")
    lines.append("rigid groups (one body each):")
    for g, grp in enumerate(morph.rigid_groups):
        mark = "  (root)" if g == morph.root_group else ""
        lines.append(f"  body {g}: {', '.join(grp)}{mark}")
    lines.append("joints (parent body -> child body):")
    for i in morph.joint_order:
        lines.append(f"  {morph.module_names[i]}: body {morph.joint_parent[i]} -> body {morph.joint_child[i]}")
    return "\n".join(lines)
