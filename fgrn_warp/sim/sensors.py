"""The tilt sensors measured from the physics state (docs/model.md §6): a Warp kernel over
(world, module, axis) and its NumPy twin.

Each module's tilt inputs are the direction of gravity in its module frame, the frame
its north hemisphere's body carries, each component g given as (1 + g) / 2. The
episode launches `tilt_inputs` before every developmental cycle (`sensors.tilt:
every_step`), inside the captured trial where the backend captures; it reads the
bodies' poses (`RobotWorlds.body_q`), which the MuJoCo C batch backend copies from its
host state when asked.

`TiltFrames` holds what does not change: each module's north body and the module
frame's orientation in that body's frame, taken from the worlds' assembled pose (so
that it holds whatever frame a backend gives its bodies).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from fgrn_warp.robot.morphology import NORTH, Morphology, Sensing


@dataclass
class TiltFrames:
    """Per module: its north hemisphere's body (index within a world) and the module
    frame in that body's frame (quaternion x, y, z, w); the axes measured."""

    north_body: wp.array  # int32 (M,)
    module_in_body: wp.array  # quat (M,)
    axes: wp.array  # int32 (K,): 0 x, 1 y, 2 z
    bodies_per_world: int

    @classmethod
    def of(
        cls, morph: Morphology, layout, assembled_body_q: np.ndarray, sensing: Sensing, device, yaw_deg: float = 0.0
    ) -> TiltFrames:
        """From the robot's layout (`RobotLayout.group_body`) and world 0's body poses at
        the assembled pose, (B, 7) position and quaternion (x, y, z, w), the robot turned
        by `yaw_deg` about the vertical (`SimConfig.initial_yaw_deg`)."""
        north_body = np.array(
            [layout.group_body[morph.hemisphere_group[2 * m + NORTH]] for m in range(morph.n_modules)]
        )
        body = assembled_body_q[north_body, 3:7].astype(np.float64)
        module = np.concatenate([morph.quats[:, 1:4], morph.quats[:, :1]], axis=1)  # wxyz -> xyzw
        if yaw_deg:  # the module frames as assembled, turned with the robot
            half = np.radians(yaw_deg) / 2
            module = quat_multiply(np.array([0.0, 0.0, np.sin(half), np.cos(half)]), module)
        relative = quat_multiply(quat_conjugate(body), module)
        return cls(
            north_body=wp.array(north_body.astype(np.int32), dtype=wp.int32, device=device),
            module_in_body=wp.array(relative.astype(np.float32), dtype=wp.quat, device=device),
            axes=wp.array(np.array(sensing.axis_indices, np.int32), dtype=wp.int32, device=device),
            bodies_per_world=int(layout.n_bodies),
        )


@wp.kernel
def _tilt_inputs(
    body_q: wp.array(dtype=wp.transform),
    north_body: wp.array(dtype=wp.int32),
    module_in_body: wp.array(dtype=wp.quat),
    axes: wp.array(dtype=wp.int32),
    bodies_per_world: int,
    column: int,
    inputs: wp.array2d(dtype=wp.float64),
):
    # Cell c = w * M + m is module m of world w; its inputs column + k the tilt of axis k.
    w, m, k = wp.tid()
    n_modules = north_body.shape[0]
    frame = wp.transform_get_rotation(body_q[w * bodies_per_world + north_body[m]]) * module_in_body[m]
    g = wp.quat_rotate_inv(frame, wp.vec3(0.0, 0.0, -1.0))
    inputs[w * n_modules + m, column + k] = (wp.float64(1.0) + wp.float64(g[axes[k]])) / wp.float64(2.0)


def tilt_inputs(frames: TiltFrames, body_q: wp.array, n_worlds: int, column: int, inputs: wp.array) -> None:
    """Write every module's tilt inputs into `inputs` (float64 (W·M, n_inputs)) from
    `column` on, from the bodies' poses `body_q` (W·B transforms). Device work only."""
    n_modules, n_axes = frames.north_body.shape[0], frames.axes.shape[0]
    wp.launch(
        _tilt_inputs,
        dim=(n_worlds, n_modules, n_axes),
        inputs=[body_q, frames.north_body, frames.module_in_body, frames.axes, frames.bodies_per_world, column],
        outputs=[inputs],
        device=inputs.device,
    )


# ---- the NumPy twin ---------------------------------------------------------------------


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugates of quaternions (..., 4) in (x, y, z, w) order."""
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products a·b of quaternions (..., 4) in (x, y, z, w) order."""
    av, aw, bv, bw = a[..., :3], a[..., 3:], b[..., :3], b[..., 3:]
    vector = aw * bv + bw * av + np.cross(av, bv)
    scalar = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    return np.concatenate([vector, scalar], axis=-1)


def tilt_reference(body_q: np.ndarray, north_body, module_in_body, axes) -> np.ndarray:
    """NumPy twin of `_tilt_inputs`, in float64: (W, M, K) tilt inputs from body poses
    (W, B, 7)."""
    frame = quat_multiply(np.asarray(body_q, np.float64)[:, north_body, 3:7], np.asarray(module_in_body, np.float64))
    # g = R(frame)^T (0, 0, -1): minus the third row of the rotation matrix.
    x, y, z, w = (frame[..., i] for i in range(4))
    row = np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1)
    return (1.0 - row[..., list(axes)]) / 2.0
