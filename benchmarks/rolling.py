"""Where the two-wheeler's speed goes (issue 14): wheel slip, contact radius, axle tilt, skid drag.

Drives the two-wheeler with its wheels only (`wheel1=left, wheel2=right`) and samples
MuJoCo's contacts every few physics steps (on MuJoCo-Warp the device data is copied
into a MuJoCo C `MjData` with `mujoco_warp.get_data_into`, so both backends are read
the same way; on Newton's own solvers, `newton_featherstone` and `newton_xpbd`, the
collision pipeline's contacts and the bodies' poses are read instead). Per wheel it prints:

- `slip`: tangential velocity of the wheel's material at its ground contact points
  (0 = rolling without slip), mean over the samples, and its ratio to the rim speed;
- `r_contact`: the contact point's distance from the hinge axis (the radius the wheel
  rolls on: 0.05775 on the tyre, 0.055 on the shell, less inside the rim);
- `tilt`: the angle of the hinge axis against the horizontal;
- `r_eff`: forward speed / wheel angular speed (the radius the robot actually rolls on).
- `omega`: the wheel's hinge speed (rad/s) against the servo's 1.047; on Newton also
  that speed from the two bodies' poses (`body`), which in maximal coordinates (XPBD)
  need not be the joint coordinate the servo reads (`newton.eval_ik`).

For the axle (the skid) it prints the ground contacts' normal load and friction drag
(N; MuJoCo only), and for the robot the velocity and the heading drift over the drive.

    .venv/bin/python benchmarks/rolling.py [--seconds 20] [--backend mujoco_warp] [--set cone=pyramidal ...]
    .venv/bin/python benchmarks/rolling.py --backend newton_xpbd [--device cuda:0]
    .venv/bin/python benchmarks/rolling.py --sweep      # the table of docs/robots.md (several settings)

`--set FIELD=VALUE` overrides a SimConfig field (YAML value syntax).
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

ROLLING_LIMIT = 1.05 * 0.055 * 1.047  # m/s, docs/atron.md §5
# axle stop, wheel1 left, wheel2 right: robot drive two_wheeler --commands wheel1=left,wheel2=right
COMMANDS = [0, -1, 1]

# Settings compared by --sweep: (label, SimConfig changes). OLD = the settings before issue 14.
OLD = {
    "cone": "pyramidal",
    "impratio": 1.0,
    "ls_iterations": 5,
    "noslip_iterations": 5,
    "friction": 1.0,
    "tyre": "hull",
}
SWEEP = [
    ("old (pyramidal, mu 1, hull tyre)", OLD),
    ("old, noslip 0", {**OLD, "noslip_iterations": 0}),
    ("old, impratio 10", {**OLD, "impratio": 10.0}),
    ("old, elliptic, impratio 10", {**OLD, "cone": "elliptic", "impratio": 10.0, "ls_iterations": 20}),
    ("old, shell mu 0.5", {**OLD, "friction": 0.5}),
    ("old, ring tyre", {**OLD, "tyre": "ring"}),
    ("new, shell mu 1.0", {"friction": 1.0}),
    ("new, hull tyre", {"tyre": "hull"}),
    ("new, noslip 5", {"noslip_iterations": 5}),
    ("new (defaults)", {}),
]


def _sim_config(changes: dict):
    from fgrn_warp.sim.config import SimConfig

    base = SimConfig()
    known = {f for f in SimConfig.__dataclass_fields__}
    return base.replace(**{k: v for k, v in changes.items() if k in known})


def _joint_q(rw) -> np.ndarray:
    """Robot 0's joint coordinates (a hinge's index is the same in Newton and MuJoCo)."""
    if rw.backend == "mujoco_batch":
        return rw.batch._qpos[0].copy()
    return rw.state_0.joint_q.numpy().copy()


def measure(changes: dict, seconds: float, sample_every: int = 5, reverse: bool = False, device="cpu") -> dict:
    """Drive the two-wheeler under SimConfig `changes`; return the contact statistics."""
    if str(changes.get("backend", "")).startswith("newton"):
        return measure_newton(changes, seconds, sample_every, reverse, device)
    import mujoco
    import warp as wp

    from fgrn_warp.robot.morphology import analyse, load_robot
    from fgrn_warp.sim.backends import robot_worlds

    cfg = _sim_config(changes)
    morph = analyse(load_robot("two_wheeler"))
    rw = robot_worlds(morph, 1, cfg, device="cpu")
    solver = rw.solver
    mjm = solver.mj_model
    mjd = solver.mj_data if rw.backend == "mujoco_cpu" else mujoco.MjData(mjm)
    names = [mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(mjm.ngeom)]
    ground = [g for g, n in enumerate(names) if n.startswith("ground")]
    module_of_geom = {g: n.rsplit("_", 2)[0] for g, n in enumerate(names) if g not in ground}
    # The hinge axis of a module: its MuJoCo hinge joint's world anchor and axis (mesh geoms
    # are re-centred and re-aligned by MuJoCo, so their frames are not the module frame).
    joint_names = [mujoco.mj_id2name(mjm, mujoco.mjtObj.mjOBJ_JOINT, j) or "" for j in range(mjm.njnt)]
    hinge_joint = {n: j for n in morph.module_names for j, jn in enumerate(joint_names) if jn == n}
    wheels = ["wheel1", "wheel2"]
    hinge_q = {name: int(rw.layout.module_q[i]) for i, name in enumerate(morph.module_names)}

    rw.settle()
    start = rw.com().numpy()[0].copy()
    rw.set_commands(-np.array(COMMANDS) if reverse else np.array(COMMANDS))
    rw.apply_commands()
    steps = round(seconds / rw.dt)
    per_period = rw.steps.period
    samples = {w: {"slip": [], "rim": [], "jitter": [], "r": [], "axial": [], "tilt": []} for w in wheels}
    skid_n, skid_t, heading = [], [], []
    q_prev = _joint_q(rw)
    hinge_start = {w: q_prev[hinge_q[w]] for w in wheels}
    for k in range(1, steps + 1):
        if k % per_period == 0:
            rw.apply_commands()
        rw.run_steps(1)
        if k % sample_every:
            continue
        if rw.backend == "mujoco_batch":
            rw.batch._batch.get_data(0, mjd)  # persistent: robot 0's whole MjData after its last step
        elif rw.backend != "mujoco_cpu":
            import mujoco_warp

            mujoco_warp.get_data_into(mjd, mjm, solver.mjw_data)
        wp.synchronize()
        f6 = np.zeros(6)
        n_by, t_by = 0.0, 0.0
        body_axis = mjd.xmat[1].reshape(3, 3)
        heading.append(math.atan2(body_axis[1, 0], body_axis[0, 0]))
        for c in range(mjd.ncon):
            g1, g2 = (int(v) for v in mjd.contact.geom[c])
            if g1 not in ground and g2 not in ground:
                continue
            g = g2 if g1 in ground else g1
            mujoco.mj_contactForce(mjm, mjd, c, f6)
            module = module_of_geom[g]
            if module == "axle":
                n_by += f6[0]
                t_by += math.hypot(f6[1], f6[2])
                continue
            if module not in wheels or f6[0] <= 0:
                continue
            p = np.array(mjd.contact.pos[c])
            body = int(mjm.geom_bodyid[g])
            vel = np.zeros(6)
            mujoco.mj_objectVelocity(mjm, mjd, mujoco.mjtObj.mjOBJ_BODY, body, vel, 0)  # [rot, lin] at xpos
            vp = vel[3:] + np.cross(vel[:3], p - mjd.xpos[body])
            slip_abs = math.hypot(vp[0], vp[1])  # ground normal is +z
            jnt = hinge_joint[module]
            o, a = mjd.xanchor[jnt], mjd.xaxis[jnt]
            rel = p - o
            axial = abs(float(np.dot(rel, a)))  # distance from the equator plane
            r = float(np.linalg.norm(rel - axial * a))
            # Signed slip along the rolling direction t (horizontal, normal to the axis):
            # the contact point's speed against the rim speed relative to the wheel centre.
            t = np.cross([0.0, 0.0, 1.0], a)
            t /= max(1e-12, np.linalg.norm(t))
            vo = vel[3:] + np.cross(vel[:3], o - mjd.xpos[body])
            s = samples[module]
            s["slip"].append(float(np.dot(vp, t)))
            s["rim"].append(float(np.dot(vo - vp, t)))
            s["jitter"].append(slip_abs)
            s["r"].append(r)
            s["axial"].append(axial)
            s["tilt"].append(math.degrees(math.asin(min(1.0, abs(a[2])))))
        skid_n.append(n_by)
        skid_t.append(t_by)
    end = rw.com().numpy()[0]
    q = _joint_q(rw)
    drive = steps * rw.dt
    d = (end - start)[:2]
    turned = {w: abs(q[hinge_q[w]] - hinge_start[w]) for w in wheels}
    velocity = float(np.linalg.norm(d) / drive)
    drift = math.degrees(abs(math.remainder(heading[-1] - heading[0], 2 * math.pi))) if heading else float("nan")
    out = {
        "backend": str(rw.backend),
        "velocity": velocity,
        "of_limit": velocity / ROLLING_LIMIT,
        "drift_deg": drift,
        "invalid": int(rw.invalid.numpy()[0]),
        "skid_normal": float(np.mean(skid_n)) if skid_n else float("nan"),
        "skid_drag": float(np.mean(skid_t)) if skid_t else float("nan"),
        "weight": float(rw.model.body_mass.numpy().sum() * 9.81),
    }
    for w in wheels:
        s = {key: np.array(v) for key, v in samples[w].items()}
        omega_mean = turned[w] / drive
        out[w] = {
            "slip": abs(float(s["slip"].mean())) if len(s["slip"]) else float("nan"),
            "slip_of_rim": abs(float(s["slip"].mean() / s["rim"].mean())) if len(s["slip"]) else float("nan"),
            "jitter": float(s["jitter"].mean()) if len(s["jitter"]) else float("nan"),
            "r_contact": float(s["r"].mean()) if len(s["r"]) else float("nan"),
            "r_min": float(s["r"].min()) if len(s["r"]) else float("nan"),
            "axial": float(s["axial"].mean()) if len(s["axial"]) else float("nan"),
            "tilt_deg": float(s["tilt"].mean()) if len(s["tilt"]) else float("nan"),
            "r_eff": velocity / omega_mean if omega_mean > 0 else float("nan"),
            "omega": omega_mean,
        }
    return out


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """v rotated by the unit quaternion q (x, y, z, w)."""
    u, w = q[:3], q[3]
    return 2.0 * np.dot(u, v) * u + (w * w - np.dot(u, u)) * v + 2.0 * w * np.cross(u, v)


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    (ax, ay, az, aw), (bx, by, bz, bw) = a, b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def measure_newton(changes: dict, seconds: float, sample_every: int, reverse: bool, device) -> dict:
    """`measure` on Newton's own solvers: the collision pipeline's contacts (those the
    last solver step used) and the bodies' poses and velocities of the current state."""
    from fgrn_warp.robot.morphology import analyse, load_robot
    from fgrn_warp.sim.backends import robot_worlds

    cfg = _sim_config(changes)
    morph = analyse(load_robot("two_wheeler"))
    rw = robot_worlds(morph, 1, cfg, device=device)
    model, lay = rw.model, rw.layout
    joint_parent, joint_child = model.joint_parent.numpy(), model.joint_child.numpy()
    X_p, X_c = model.joint_X_p.numpy(), model.joint_X_c.numpy()
    shape_body, body_com = model.shape_body.numpy(), model.body_com.numpy()
    names = list(morph.module_names)
    wheels = ["wheel1", "wheel2"]
    axle_body = int(joint_parent[lay.module_joint[names.index("wheel1")]])

    rw.reset()
    rw.settle()
    start = rw.com().numpy()[0].copy()
    rw.set_commands(-np.array(COMMANDS) if reverse else np.array(COMMANDS))
    steps = round(seconds / rw.dt)
    keys = ("slip", "rim", "jitter", "r", "axial", "tilt", "q", "q_body")
    samples = {w: {k: [] for k in keys} for w in wheels}
    heading, reference = [], {w: [] for w in wheels}
    for k in range(steps):
        if k % rw.steps.period == 0:
            rw.apply_commands()
        rw.run_steps(1)
        if (k + 1) % sample_every:
            continue
        st, c = rw.state_0, rw.contacts
        bq, bqd, jq = st.body_q.numpy(), st.body_qd.numpy(), st.joint_q.numpy()
        target = rw.control.joint_target_q.numpy()
        n = int(c.rigid_contact_count.numpy()[0])
        s0, s1 = c.rigid_contact_shape0.numpy()[:n], c.rigid_contact_shape1.numpy()[:n]
        p0, p1 = c.rigid_contact_point0.numpy()[:n], c.rigid_contact_point1.numpy()[:n]
        x_axle = _rotate(bq[axle_body][3:], np.array([1.0, 0.0, 0.0]))
        heading.append(math.atan2(x_axle[1], x_axle[0]))
        for w in wheels:
            i = names.index(w)
            j = int(lay.module_joint[i])
            par, ch = int(joint_parent[j]), int(joint_child[j])
            frame_p = _quat_mul(bq[par][3:], X_p[j][3:])
            frame_c = _quat_mul(bq[ch][3:], X_c[j][3:])
            rel = _quat_mul(frame_p * np.array([-1.0, -1.0, -1.0, 1.0]), frame_c)
            s = samples[w]
            s["q"].append(float(jq[lay.module_q[i]]))
            s["q_body"].append(2.0 * math.atan2(rel[2], rel[3]))  # the hinge angle from the two bodies
            reference[w].append(float(target[lay.module_q[i]]))
            a = _rotate(frame_p, np.array([0.0, 0.0, 1.0]))
            o = bq[par][:3] + _rotate(bq[par][3:], X_p[j][:3])
            com = bq[ch][:3] + _rotate(bq[ch][3:], body_com[ch])
            for t in range(n):
                b0 = shape_body[s0[t]] if s0[t] >= 0 else -1
                b1 = shape_body[s1[t]] if s1[t] >= 0 else -1
                if {int(b0), int(b1)} != {ch, -1}:
                    continue
                p = bq[ch][:3] + _rotate(bq[ch][3:], p0[t] if b0 == ch else p1[t])
                if p[2] > 2e-3:  # a contact pair reported before touching
                    continue
                vp = bqd[ch][:3] + np.cross(bqd[ch][3:], p - com)
                vo = bqd[ch][:3] + np.cross(bqd[ch][3:], o - com)
                axial = abs(float(np.dot(p - o, a)))
                tdir = np.cross([0.0, 0.0, 1.0], a)
                tdir /= max(1e-12, np.linalg.norm(tdir))
                s["slip"].append(float(np.dot(vp, tdir)))
                s["rim"].append(float(np.dot(vo - vp, tdir)))
                s["jitter"].append(math.hypot(vp[0], vp[1]))
                s["r"].append(float(np.linalg.norm(p - o - axial * a)))
                s["axial"].append(axial)
                s["tilt"].append(math.degrees(math.asin(min(1.0, abs(a[2])))))
    end = rw.com().numpy()[0]
    drive = steps * rw.dt
    velocity = float(np.linalg.norm((end - start)[:2]) / drive)
    span = (len(heading) - 1) * sample_every * rw.dt
    out = {
        "backend": str(rw.backend),
        "velocity": velocity,
        "of_limit": velocity / ROLLING_LIMIT,
        "drift_deg": math.degrees(abs(math.remainder(heading[-1] - heading[0], 2 * math.pi))),
        "invalid": int(rw.invalid.numpy()[0]),
        "skid_normal": float("nan"),
        "skid_drag": float("nan"),
        "weight": float(rw.model.body_mass.numpy().sum() * 9.81),
    }
    for w in wheels:
        s = {key: np.array(v) for key, v in samples[w].items()}
        omega = abs(s["q"][-1] - s["q"][0]) / span
        q_body = np.unwrap(s["q_body"])
        out[w] = {
            "slip": abs(float(s["slip"].mean())),
            "slip_of_rim": abs(float(s["slip"].mean() / s["rim"].mean())),
            "jitter": float(s["jitter"].mean()),
            "r_contact": float(s["r"].mean()),
            "r_min": float(s["r"].min()),
            "axial": float(s["axial"].mean()),
            "tilt_deg": float(s["tilt"].mean()),
            "r_eff": velocity / omega if omega > 0 else float("nan"),
            "omega": omega,
            "omega_body": abs(q_body[-1] - q_body[0]) / span,
            "omega_reference": abs(reference[w][-1] - reference[w][0]) / span,
            "contacts": len(s["r"]) / len(heading),
        }
    return out


def report(label: str, r: dict) -> str:
    w1, w2 = r["wheel1"], r["wheel2"]
    bad = f"  INVALID {r['invalid']}" if r["invalid"] else ""
    r_min = min(w1["r_min"], w2["r_min"])
    return (
        f"{label:<38} {r['backend']:<11} v {r['velocity']:.5f} ({r['of_limit'] * 100:5.1f} %) "
        f"drift {r['drift_deg']:5.1f} deg | "
        f"slip {w1['slip'] * 1000:5.2f}/{w2['slip'] * 1000:5.2f} mm/s ({w1['slip_of_rim'] * 100:4.1f} % of rim, "
        f"|v| {w1['jitter'] * 1000:5.1f}) | "
        f"r_contact {w1['r_contact'] * 1000:5.2f}/{w2['r_contact'] * 1000:5.2f} mm (min {r_min * 1000:5.2f}) "
        f"axial {w1['axial'] * 1000:+5.1f} mm | tilt {w1['tilt_deg']:4.2f}/{w2['tilt_deg']:4.2f} deg | "
        f"r_eff {w1['r_eff'] * 1000:5.2f} mm | skid N {r['skid_normal']:5.2f} of {r['weight']:5.2f} N, "
        f"drag {r['skid_drag']:5.2f} N" + bad + _omegas(r)
    )


def _omegas(r: dict) -> str:
    """The wheels' hinge speeds (rad/s): the joint coordinate's, the bodies' (Newton), the servo reference's."""
    w1 = r["wheel1"]
    if "omega_body" not in w1:
        return ""
    return "".join(
        f" | {w} omega {r[w]['omega']:.4f} (bodies {r[w]['omega_body']:.4f}, reference {r[w]['omega_reference']:.4f})"
        f" rad/s, {r[w]['contacts']:.1f} ground contacts"
        for w in ("wheel1", "wheel2")
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument(
        "--backend",
        default="mujoco_warp",
        help="mujoco_warp, mujoco_cpu, mujoco_batch, both (the first two), newton_featherstone or newton_xpbd",
    )
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="SimConfig override")
    parser.add_argument("--sweep", action="store_true", help="compare the settings of SWEEP")
    parser.add_argument("--reverse", action="store_true", help="drive backwards (wheel1=right, wheel2=left)")
    parser.add_argument("--device", default="cpu", help="Warp device of the Newton backends (cpu, cuda:0)")
    args = parser.parse_args(argv)
    import warp as wp

    wp.config.quiet = True
    wp.config.log_level = wp.LOG_WARNING
    warnings.filterwarnings("ignore", module="newton")
    backends = ["mujoco_warp", "mujoco_cpu"] if args.backend == "both" else [args.backend]
    changes = {}
    for item in args.set:
        key, _, value = item.partition("=")
        changes[key] = yaml.safe_load(value)
    runs = SWEEP if args.sweep else [(" ".join(args.set) or "defaults", changes)]
    for backend in backends:
        for label, ch in runs:
            run = {**ch, **({} if args.sweep else changes), "backend": backend}
            print(report(label, measure(run, args.seconds, reverse=args.reverse, device=args.device)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
