"""The replay in 3-D: the recorded body poses played on a MuJoCo scene (MJCF) of the
robot and drawn offscreen with `mujoco.Renderer`.

Every Newton body becomes a mocap body carrying its hemispheres at their shape
transforms: each hemisphere a faceted dome in its module's colour (north darker,
failed modules grey), a dark tyre ring on a wheel's north rim, its four connectors
marked (male: a dark stud, female: a pale disc). A chequered floor (10 cm squares)
and a camera that follows the centre of mass.

OpenGL comes from EGL (a GPU, or Mesa's software renderer) or OSMesa. MuJoCo picks its
GL platform when it is first imported, and PyOpenGL can bind only one platform per
process, so `gl_backend` tries each in a short child process first and the one that
works is then used here. `None` means no 3-D here; `animation` then draws 2-D views.
"""

from __future__ import annotations

import importlib
import math
import os
import subprocess
import sys

import numpy as np

from fgrn_warp.replay.record import Replay

WIDTH, HEIGHT = 640, 480  # px of every 3-D frame
BACKENDS = ("egl", "osmesa")  # tried in this order unless MUJOCO_GL names one
GL_HELP = (
    "for the 3-D view install EGL or OSMesa (Debian/Ubuntu: apt-get install libegl1 libosmesa6) "
    "or set MUJOCO_GL=egl|osmesa|glfw"
)
FLOOR_SQUARE = 0.1  # m, side of one floor square
_PROBE = """
import mujoco
m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="1 1 .1" type="plane"/></worldbody></mujoco>')
r = mujoco.Renderer(m, 8, 8)
r.update_scene(mujoco.MjData(m))
r.render()
r.close()
"""
_found: dict[str, str | None] = {}  # backend -> None (works) or why not, once per process


def gl_backend() -> tuple[str | None, str]:
    """(the GL platform that renders here, or None; why not, when None)."""
    chosen = os.environ.get("MUJOCO_GL", "").strip().lower()
    if chosen in ("disable", "disabled", "off", "false", "0"):
        return None, f"MUJOCO_GL={chosen} turns rendering off"
    candidates = (chosen,) if chosen in ("egl", "osmesa", "glfw") else BACKENDS
    pinned = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    if pinned or "OpenGL" in sys.modules:  # PyOpenGL is bound (or about to be) to one platform
        candidates = tuple(c for c in candidates if c == (pinned or c)) or candidates[:0]
    reasons = []
    for backend in candidates:
        if backend not in _found:
            _found[backend] = _probe(backend)
        if _found[backend] is None:
            return backend, ""
        reasons.append(f"{backend}: {_found[backend]}")
    if not candidates:
        reasons.append(f"PYOPENGL_PLATFORM={pinned} is none of {', '.join(BACKENDS)}")
    return None, "; ".join(reasons)


def _probe(backend: str) -> str | None:
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM="" if backend == "glfw" else backend)
    try:
        out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"{type(exc).__name__}: {exc}"
    if out.returncode == 0:
        return None
    lines = [line.strip() for line in out.stderr.splitlines() if line.strip() and not line.startswith(" ")]
    errors = [line for line in lines if "Error" in line or "error" in line]
    return (errors or lines or [f"exit status {out.returncode}"])[-1][:160]


def _renderer(model, backend: str, width: int, height: int):
    """mujoco.Renderer on `backend`'s GL context, whatever MUJOCO_GL said at import."""
    import mujoco
    from mujoco.rendering.classic import gl_context

    if backend != "glfw":
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    context = importlib.import_module(f"mujoco.{backend}").GLContext
    saved = getattr(gl_context, "GLContext", None)
    gl_context.GLContext = context  # the Renderer makes its context from this name
    try:
        return mujoco.Renderer(model, height, width)
    finally:
        gl_context.GLContext = saved


# ---- the scene ----------------------------------------------------------------------------


def _hemisphere_mesh(radius: float) -> tuple[np.ndarray, np.ndarray]:
    from fgrn_warp.robot.newton_model import hemisphere_hull

    verts, tris = hemisphere_hull(radius, rings=7, segments=32)
    return verts, tris.reshape(-1, 3)


def _shapes(replay: Replay) -> list[dict]:
    """Each hemisphere of world 0: body, shape transform in the body frame, module, side."""
    model, morph = replay.model, replay.morph
    labels = list(model.shape_label)
    bodies = model.shape_body.numpy()
    xforms = model.shape_transform.numpy()
    names = {name: i for i, name in enumerate(morph.module_names)}
    shapes, seen = [], set()
    for s, label in enumerate(labels):
        name, _, side = str(label).rsplit("/", 1)[-1].rpartition("_")
        if bodies[s] < 0 or side not in ("N", "S") or name not in names or (name, side) in seen:
            continue  # the ground, or a copy in another world
        seen.add((name, side))
        shapes.append(
            {
                "body": int(bodies[s]),
                "pos": xforms[s, :3],
                "quat_xyzw": xforms[s, 3:7],
                "module": names[name],
                "north": side == "N",
            }
        )
    return shapes


def _vec(v) -> str:
    return " ".join(f"{float(x):.6g}" for x in v)


def _quat_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """wxyz rotation taking unit vector a to unit vector b (not antiparallel)."""
    w = 1.0 + float(a @ b)
    q = np.array([w, *np.cross(a, b)])
    return q / np.linalg.norm(q)


def scene_xml(replay: Replay) -> str:
    """MJCF of the replay's robot: one mocap body per Newton body (same order)."""
    from fgrn_warp.replay.frames import module_colours
    from fgrn_warp.robot.morphology import CONNECTORS_MODULE_FRAME

    morph = replay.morph
    radius = float(morph.spec.radius)
    tyre = float(morph.spec.tyre_scale) * radius
    verts, faces = _hemisphere_mesh(radius)
    colours = module_colours(morph.n_modules, replay.failed)
    n_bodies = replay.body_q.shape[1]
    flip = np.diag([1.0, -1.0, -1.0])  # the south hemisphere's shape frame (newton_model)
    geoms: list[list[str]] = [[] for _ in range(n_bodies)]
    for sh in _shapes(replay):
        i, north = sh["module"], sh["north"]
        x, y, z, w = sh["quat_xyzw"]
        frame = f'pos="{_vec(sh["pos"])}" quat="{_vec((w, x, y, z))}"'
        # Two shades: north the module's colour darkened, south paled toward white.
        shade = colours[i] * 0.62 if north else 0.55 * colours[i] + 0.45
        g = geoms[sh["body"]]
        g.append(f"<frame {frame}>")
        g.append(f'<geom type="mesh" mesh="hemisphere" rgba="{_vec(shade)} 1" material="shell"/>')
        if north:  # the seam between the hemispheres, where they turn
            g.append(f'<geom type="cylinder" size="{radius * 1.004:.5f} 0.0012" rgba="0.1 0.1 0.1 1"/>')
        if north and morph.wheel[i]:  # the rubber ring on the north rim
            g.append(f'<geom type="cylinder" size="{tyre:.5f} 0.009" pos="0 0 -0.011" rgba="0.12 0.12 0.12 1"/>')
        ks = range(4) if north else range(4, 8)
        for k in ks:
            p = CONNECTORS_MODULE_FRAME[k] if north else flip @ CONNECTORS_MODULE_FRAME[k]
            out = p / np.linalg.norm(p)
            q = _quat_between(np.array([0.0, 0.0, 1.0]), out)
            if k % 2 == 0:  # male: a stud standing out of the shell
                g.append(
                    f'<geom type="cylinder" size="0.0065 0.004" pos="{_vec(out * radius)}" quat="{_vec(q)}" '
                    'rgba="0.15 0.15 0.17 1"/>'
                )
            else:  # female: a pale disc flush with it
                g.append(
                    f'<geom type="cylinder" size="0.009 0.0012" pos="{_vec(out * (radius - 0.0005))}" '
                    f'quat="{_vec(q)}" rgba="0.93 0.93 0.9 1"/>'
                )
        g.append("</frame>")
    bodies = "\n".join(f'<body name="b{b}" mocap="true">{"".join(g)}</body>' for b, g in enumerate(geoms))
    return f"""<mujoco model="{morph.spec.name}">
  <compiler angle="radian"/>
  <visual>
    <global offwidth="{WIDTH}" offheight="{HEIGHT}"/>
    <quality shadowsize="2048" offsamples="4"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45" specular="0.1 0.1 0.1"/>
    <map znear="0.01" zfar="50"/>
  </visual>
  <default><geom contype="0" conaffinity="0" group="1"/></default>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.78 0.84 0.92" rgb2="0.96 0.97 0.98"
             width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.90 0.90 0.88" rgb2="0.84 0.84 0.82"
             width="256" height="256" mark="edge" markrgb="0.68 0.68 0.66"/>
    <material name="floor" texture="grid" texrepeat="{1 / FLOOR_SQUARE:g} {1 / FLOOR_SQUARE:g}" texuniform="true"/>
    <material name="shell" specular="0.35" shininess="0.6" reflectance="0"/>
    <mesh name="hemisphere" vertex="{_vec(verts.reshape(-1))}"
          face="{" ".join(str(int(v)) for v in faces.reshape(-1))}"/>
  </asset>
  <worldbody>
    <light directional="true" pos="0 0 5" dir="-0.3 -0.4 -1" diffuse="0.55 0.55 0.55" castshadow="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="floor"/>
    {bodies}
  </worldbody>
</mujoco>"""


# ---- the frames ---------------------------------------------------------------------------


def frames(replay: Replay, backend: str, width: int = WIDTH, height: int = HEIGHT):
    """Yield every animation frame as an RGB uint8 array (height, width, 3)."""
    import mujoco
    from PIL import Image, ImageDraw

    from fgrn_warp.replay.frames import frame_title, travel_axis
    from fgrn_warp.replay.record import hemisphere_positions

    model = mujoco.MjModel.from_xml_string(scene_xml(replay))
    data = mujoco.MjData(model)
    renderer = _renderer(model, backend, width, height)
    try:
        com = replay.frame_com
        balls = hemisphere_positions(replay)
        reach = float(np.max(np.linalg.norm(balls[..., :2] - com[:, None, :2], axis=-1))) + replay.hemispheres.radius
        travel = travel_axis(com)
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        # Looking across the travel from its right, a little behind: the gait's motion reads left to right.
        camera.azimuth = math.degrees(math.atan2(travel[1], travel[0])) - 90.0 - 25.0
        camera.elevation = -32.0
        camera.distance = max(0.6, 3.2 * reach)
        q = replay.body_q
        for f in range(len(q)):
            data.mocap_pos[:] = q[f, :, :3]
            data.mocap_quat[:] = q[f][:, [6, 3, 4, 5]]  # xyzw -> wxyz
            mujoco.mj_kinematics(model, data)
            camera.lookat[:] = (com[f, 0], com[f, 1], max(float(com[f, 2]), 0.05))
            renderer.update_scene(data, camera)
            image = Image.fromarray(renderer.render())
            ImageDraw.Draw(image).text((8, 6), frame_title(replay, f), fill=(20, 20, 20))
            yield np.asarray(image)
    finally:
        renderer.close()
