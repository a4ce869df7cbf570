"""Newton assembly of an analysed ATRON robot (docs/atron.md §1, §2, §4).

One rigid body per rigid group with convex faceted-hemisphere hulls, mass and
inertia of solid hemispheres, one revolute joint per module, the root body on a free
joint; `build_model` replicates the robot into any number of worlds on one ground
plane. Nothing here knows about genomes or the servo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import newton
import numpy as np
import warp as wp

from fgrn_warp.robot.model_config import RobotModelConfig
from fgrn_warp.robot.morphology import NORTH, Morphology, quat_to_matrix

PLACEMENT_CLEARANCE = 1e-3  # m, lowest hull point above the ground at assembly


def hemisphere_hull(radius: float, rings: int, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """Faceted north hemisphere (dome toward -z, flat face on z = 0) of `radius`.

    Vertices lie on the sphere: an equator ring of `segments`, `rings` latitude rings
    with fewer vertices toward the pole, and the pole. Returns (vertices (V,3), triangle
    indices (T*3,)) of a closed convex mesh with outward winding.
    """
    verts = []
    ring_starts = []
    ring_sizes = []
    for i in range(rings + 1):
        lat = (math.pi / 2) * i / (rings + 1)
        n = segments if i == 0 else max(4, round(segments * math.cos(lat)))
        ring_starts.append(len(verts))
        ring_sizes.append(n)
        for j in range(n):
            phi = 2 * math.pi * j / n
            verts.append(
                (
                    radius * math.cos(lat) * math.cos(phi),
                    radius * math.cos(lat) * math.sin(phi),
                    -radius * math.sin(lat),
                )
            )
    pole = len(verts)
    verts.append((0.0, 0.0, -radius))
    v = np.array(verts, dtype=np.float64)
    tris = []
    # Flat face: a fan over the equator ring.
    for j in range(1, segments - 1):
        tris.append((0, j, j + 1))
    # Band between neighbouring rings: zip the two rings by azimuth.
    for r in range(rings):
        a0, na, b0, nb = ring_starts[r], ring_sizes[r], ring_starts[r + 1], ring_sizes[r + 1]
        i = j = 0
        while i < na or j < nb:
            if j >= nb or (i < na and (i + 1) / na <= (j + 1) / nb):
                tris.append((a0 + i % na, a0 + (i + 1) % na, b0 + j % nb))
                i += 1
            else:
                tris.append((a0 + i % na, b0 + (j + 1) % nb, b0 + j % nb))
                j += 1
    # Cap: a fan from the last ring to the pole.
    c0, nc = ring_starts[-1], ring_sizes[-1]
    for j in range(nc):
        tris.append((c0 + j, c0 + (j + 1) % nc, pole))
    # Orient every triangle outward (the hull is convex, so compare with the centroid).
    centre = v.mean(axis=0)
    out = []
    for a, b, c in tris:
        normal = np.cross(v[b] - v[a], v[c] - v[a])
        out.append((a, b, c) if np.dot(normal, v[a] - centre) > 0 else (a, c, b))
    return v, np.array(out, dtype=np.int32).reshape(-1)


def hemisphere_inertia(mass: float, radius: float) -> tuple[float, np.ndarray]:
    """(COM offset from the flat face along the dome, inertia about the COM in the hemisphere frame).

    Solid hemisphere (docs/atron.md §1 choice): COM 3R/8 from the equator plane,
    I_axis = 2/5 m R^2, I_transverse = 83/320 m R^2.
    """
    i_axis = 0.4 * mass * radius**2
    i_trans = (83.0 / 320.0) * mass * radius**2
    return 3.0 * radius / 8.0, np.diag([i_trans, i_trans, i_axis])


@dataclass
class RobotLayout:
    """Per-world index maps from modules/groups to Newton bodies, joints and coordinates."""

    n_bodies: int  # bodies per world (= rigid groups)
    group_body: np.ndarray  # (G,) body index within a world of each rigid group
    module_joint: np.ndarray  # (M,) joint index within a world
    module_q: np.ndarray  # (M,) joint_q coordinate index within a world
    module_qd: np.ndarray  # (M,) joint_qd / dof index within a world
    module_sign: np.ndarray  # (M,) +1 if the joint's child is the north hemisphere
    coords_per_world: int
    dofs_per_world: int
    joints_per_world: int
    hull_vertices: int  # vertices of one hemisphere hull


def penalty_material(cfg: RobotModelConfig) -> dict:
    """The ShapeConfig contact stiffness, damping and friction slope of Newton's own
    solvers (the newton_* backends); none for MuJoCo, whose models keep Newton's defaults."""
    if cfg.penalty is None:
        return {}
    return {"ke": cfg.penalty.ke, "kd": cfg.penalty.kd, "kf": cfg.penalty.kf}


def tyre_mu(cfg: RobotModelConfig) -> float:
    """The tyre's shape friction. MuJoCo gives a contact the larger friction of its two
    geoms; Newton's own solvers their mean. With the floor at the shell's value, a tyre
    of 2 tyre_friction - friction gives every pair MuJoCo's value: shell-floor and
    shell-shell `friction`, tyre-floor and tyre-shell `tyre_friction`."""
    if not cfg.mean_friction:
        return cfg.tyre_friction
    return 2.0 * cfg.tyre_friction - min(cfg.friction, cfg.tyre_friction)


def build_robot(morph: Morphology, cfg: RobotModelConfig) -> tuple[newton.ModelBuilder, RobotLayout]:
    """A ModelBuilder holding one robot resting on z = 0 (ground not included)."""
    spec = morph.spec
    b = newton.ModelBuilder()
    shape_cfg = newton.ModelBuilder.ShapeConfig(
        mu=cfg.friction,
        density=0.0,  # mass and inertia are set per body from docs/atron.md §1
        mu_torsional=0.0,
        mu_rolling=0.0,
        # No speculative gap: Newton's default 0.1 m makes MuJoCo report every
        # hemisphere within 10 cm as a (inactive) contact, which costs time.
        gap=cfg.contact_gap,
        **penalty_material(cfg),
    )
    # Hard plastic shells and rubber tyres (docs/robots.md, "Contact model").
    tyre_cfg = newton.ModelBuilder.ShapeConfig(
        mu=tyre_mu(cfg), density=0.0, mu_torsional=0.0, mu_rolling=0.0, gap=cfg.contact_gap, **penalty_material(cfg)
    )
    verts, tris = hemisphere_hull(spec.radius, cfg.hull_rings, cfg.hull_segments)
    mesh = newton.Mesh(verts.astype(np.float32), tris, compute_inertia=False)
    ring = cfg.tyre == "ring"
    tyre_radius = spec.tyre_scale * spec.radius
    # The ring: a cylinder about the hinge axis on the north side of the equator plane
    # (module frame z in [-tyre_width, 0]); its rim is the tyre the wheel rolls on.
    phi = np.linspace(0.0, 2 * np.pi, 96, endpoint=False)
    ring_points = np.concatenate(
        [
            np.stack([tyre_radius * np.cos(phi), tyre_radius * np.sin(phi), np.full_like(phi, z)], axis=1)
            for z in (0.0, -cfg.tyre_width)
        ]
    )

    n_mod = morph.n_modules
    rots = np.array([quat_to_matrix(q) for q in morph.quats])
    # Hemisphere h of module i: frame = module frame, flipped for the south one so
    # that the same north mesh (dome toward -z) serves both.
    flip = np.diag([1.0, -1.0, -1.0])  # 180 deg about x: dome toward +z

    def hemi_rot(h: int) -> np.ndarray:
        r = rots[h // 2]
        return r if h % 2 == NORTH else r @ flip

    def has_tyre(h: int) -> bool:
        return h % 2 == NORTH and bool(morph.wheel[h // 2])

    def hemi_scale(h: int) -> float:
        return spec.tyre_scale if (has_tyre(h) and not ring) else 1.0

    # Lowest hull (and tyre ring) point of the assembled robot -> lift so it sits just above z = 0.
    min_z = min(
        float(np.min((hemi_rot(h) @ (verts.T * hemi_scale(h)))[2] + morph.centres[h // 2][2])) for h in range(2 * n_mod)
    )
    for h in range(2 * n_mod):
        if has_tyre(h) and ring:
            min_z = min(min_z, float(np.min((rots[h // 2] @ ring_points.T)[2] + morph.centres[h // 2][2])))
    lift = np.array([0.0, 0.0, PLACEMENT_CLEARANCE - min_z])

    hemi_mass = spec.mass / 2.0
    com_off, inertia_local = hemisphere_inertia(hemi_mass, spec.radius)
    n_groups = morph.n_groups
    origins = np.zeros((n_groups, 3))
    masses = np.zeros(n_groups)
    coms = np.zeros((n_groups, 3))
    inertias = np.zeros((n_groups, 3, 3))
    members = [[h for h in range(2 * n_mod) if morph.hemisphere_group[h] == g] for g in range(n_groups)]
    for g, hs in enumerate(members):
        origins[g] = np.mean([morph.centres[h // 2] for h in hs], axis=0) + lift
        hemi_coms = []
        for h in hs:
            r = hemi_rot(h)
            hemi_coms.append(morph.centres[h // 2] + lift + r @ np.array([0.0, 0.0, -com_off]))
        masses[g] = hemi_mass * len(hs)
        c = np.mean(hemi_coms, axis=0)
        coms[g] = c - origins[g]
        inertia = np.zeros((3, 3))
        for h, hc in zip(hs, hemi_coms):
            r = hemi_rot(h)
            d = hc - c
            inertia += r @ inertia_local @ r.T + hemi_mass * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
        inertias[g] = inertia

    # Bodies in articulation order: root first, then children of each joint in tree order.
    body_of_group = np.full(n_groups, -1, dtype=np.int64)
    group_order = [morph.root_group] + [int(morph.joint_child[i]) for i in morph.joint_order]
    # The whole robot turned about the vertical through its centre (`cfg.yaw_deg`): the
    # bodies' poses alone, since shapes, inertias and joints sit in the bodies' frames.
    turned = _turned_about_vertical(cfg.yaw_deg, np.mean(morph.centres, axis=0) + lift)
    for g in group_order:
        body = b.add_link(
            xform=turned(origins[g]),
            com=wp.vec3(*coms[g]),
            inertia=wp.mat33(*inertias[g].reshape(-1)),
            mass=float(masses[g]),
            lock_inertia=True,
            label="+".join(morph.rigid_groups[g]),
        )
        body_of_group[g] = body
        for h in members[g]:
            i = h // 2
            q = _quat_xyzw_from_matrix(hemi_rot(h))
            s = hemi_scale(h)
            b.add_shape_convex_hull(
                body,
                xform=wp.transform(wp.vec3(*(morph.centres[i] + lift - origins[g])), wp.quat(*q)),
                mesh=mesh,
                scale=wp.vec3(s, s, s),
                cfg=tyre_cfg if (has_tyre(h) and not ring) else shape_cfg,
                label=f"{morph.module_names[i]}_{'NS'[h % 2]}",
            )
            if has_tyre(h) and ring:
                centre = morph.centres[i] + lift + rots[i] @ np.array([0.0, 0.0, -0.5 * cfg.tyre_width])
                b.add_shape_cylinder(
                    body,
                    xform=wp.transform(wp.vec3(*(centre - origins[g])), wp.quat(*_quat_xyzw_from_matrix(rots[i]))),
                    radius=tyre_radius,
                    half_height=0.5 * cfg.tyre_width,
                    cfg=tyre_cfg,
                    label=f"{morph.module_names[i]}_tyre",
                )

    joints = [b.add_joint_free(child=int(body_of_group[morph.root_group]), label="root_free")]
    module_joint = np.zeros(n_mod, dtype=np.int64)
    sign = np.zeros(n_mod, dtype=np.float64)
    for i in morph.joint_order:
        gp, gc = int(morph.joint_parent[i]), int(morph.joint_child[i])
        centre = morph.centres[i] + lift
        q_mod = _quat_xyzw_from_matrix(rots[i])
        j = b.add_joint_revolute(
            parent=int(body_of_group[gp]),
            child=int(body_of_group[gc]),
            parent_xform=wp.transform(wp.vec3(*(centre - origins[gp])), wp.quat(*q_mod)),
            child_xform=wp.transform(wp.vec3(*(centre - origins[gc])), wp.quat(*q_mod)),
            axis=(0.0, 0.0, 1.0),
            target_q=0.0,
            target_ke=cfg.servo_kp,
            target_kd=cfg.servo_kd,
            armature=cfg.armature,
            effort_limit=spec.torque,
            actuator_mode=newton.JointTargetMode.POSITION,
            collision_filter_parent=True,  # docs/atron.md §4: bodies sharing a joint don't collide
            label=morph.module_names[i],
        )
        module_joint[i] = j
        # Joint angle = child relative to parent about the module's +z; the hinge
        # angle is north relative to south (docs/atron.md §3), so flip when the child is south.
        sign[i] = -1.0 if morph.joint_child_is_south[i] else 1.0
        joints.append(j)
    b.add_articulation(joints, label=spec.name)

    q_start = np.asarray(b.joint_q_start, dtype=np.int64)
    qd_start = np.asarray(b.joint_qd_start, dtype=np.int64)
    layout = RobotLayout(
        n_bodies=b.body_count,
        group_body=body_of_group,
        module_joint=module_joint,
        module_q=q_start[module_joint],
        module_qd=qd_start[module_joint],
        module_sign=sign,
        coords_per_world=b.joint_coord_count,
        dofs_per_world=b.joint_dof_count,
        joints_per_world=b.joint_count,
        hull_vertices=len(verts),
    )
    return b, layout


ROBOT_SPACING = 8.0  # m between robots sharing one world (far beyond any 50 s trial)
ROBOTS_PER_ROW = 8


def robot_offsets(n_robots: int) -> np.ndarray:
    """(n, 3) placement of robot k when all robots share one world.

    A fixed 8-column grid, so robot k sits at the same place whatever the batch size
    (its arithmetic, and so its trajectory, does not depend on how many robots follow).
    """
    k = np.arange(n_robots)
    return np.stack([(k % ROBOTS_PER_ROW) * ROBOT_SPACING, (k // ROBOTS_PER_ROW) * ROBOT_SPACING, 0.0 * k], axis=1)


def build_model(
    morph: Morphology, n_robots: int, cfg: RobotModelConfig, device=None, separate_worlds: bool = True
) -> tuple[newton.Model, RobotLayout]:
    """Finalised Newton model with `n_robots` copies of the robot on one ground plane.

    `separate_worlds=True`: one Newton world per robot, all at the origin.
    `separate_worlds=False`: all robots in one world at `robot_offsets` (for MuJoCo C,
    which simulates a single world).
    """
    robot, layout = build_robot(morph, cfg)
    scene = newton.ModelBuilder()
    if separate_worlds:
        scene.replicate(robot, n_robots)
    else:
        xforms = [wp.transform(wp.vec3(*o), wp.quat_identity()) for o in robot_offsets(n_robots)]
        scene.replicate(robot, n_robots, separate_worlds=False, xforms=xforms)
    # MuJoCo takes the larger friction of a contact's two geoms: the floor gets the
    # smaller material value, so shell-floor contacts get `friction` and tyre-floor
    # contacts `tyre_friction` (docs/robots.md, "Contact model").
    # Newton's own solvers take the mean instead (`tyre_mu`).
    floor_mu = min(cfg.friction, cfg.tyre_friction)
    scene.add_ground_plane(
        cfg=newton.ModelBuilder.ShapeConfig(
            mu=floor_mu, mu_torsional=0.0, mu_rolling=0.0, gap=cfg.contact_gap, **penalty_material(cfg)
        )
    )
    model = scene.finalize(device=device)
    return model, layout


def _turned_about_vertical(yaw_deg: float, centre: np.ndarray):
    """The pose of a body at `position` (axes as the world's) after the robot turns by
    `yaw_deg` about the vertical through `centre`; at 0 exactly the unturned pose."""
    if not yaw_deg:
        return lambda position: wp.transform(wp.vec3(*position), wp.quat_identity())
    yaw = math.radians(yaw_deg)
    c, s = math.cos(yaw), math.sin(yaw)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    rotation = wp.quat(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    return lambda position: wp.transform(wp.vec3(*(centre + rz @ (np.asarray(position) - centre))), rotation)


def _quat_xyzw_from_matrix(r: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w), Warp's order, of rotation matrix `r`."""
    tr = np.trace(r)
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w, x, y, z = 0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
        w, x, y, z = (r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s
    elif r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
        w, x, y, z = (r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
        w, x, y, z = (r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return (x / n, y / n, z / n, w / n)
