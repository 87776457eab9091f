"""Scripted experts for the Franka Kitchen tasks, driven by privileged simulator state.

Each task is a waypoint state machine over a *grasp frame* (a pose of the fingertips) attached
to the task's object:

1. ``standoff``: the fingertips go to a point backed off from the grasp point along the
   gripper's pointing axis, gripper open;
2. ``approach``: they slide in along that axis onto the switch lever / handle / knob;
3. ``close``: the gripper closes on it for a few steps;
4. ``move``: an articulated object (light switch, slide cabinet, microwave door, bottom
   burner knob) is dragged toward its goal by a "carrot": the grasp frame advanced a little
   along the object's joint (turned about its hinge axis or slid along its slide axis) from
   where the joint is now; the kettle is instead ``lift``-ed, ``carry``-ed to the top-left
   burner and let down (``place``).

If the fingers close on nothing during 4 (the object slipped out), the expert grasps again.

Control: the fingertip pose is servoed through MuJoCo's site Jacobian (``mj_jacSite``) with a
damped least-squares pseudo-inverse, a null-space pull toward the start posture and joints at
a limit frozen. gymnasium-robotics' kitchen turns an action ``a`` into position-servo targets
``qpos + ACTION_SCALE * a * KITCHEN_DT``; :func:`joint_action` inverts that for a wanted joint
velocity, adding the gap that holds the arm up against gravity (``qfrc_bias / kp``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from gymnasium_robotics.envs.franka_kitchen.kitchen_env import OBS_ELEMENT_GOALS

SCRIPTED_KITCHEN_TASKS: tuple[str, ...] = (
    "kitchen-light",
    "kitchen-slide",
    "kitchen-microwave",
    "kitchen-burner",
    "kitchen-kettle",
)

EE_SITE = "end_effector"  # the Franka's flange site (on panda0_link7)
TIP_OFFSET = 0.025  # m, from EE_SITE along its z axis to the middle of the finger pads
ARM_DOFS = 7  # arm joints (then the two finger joints)
KITCHEN_DT = 0.08  # s, one kitchen step (40 physics steps of 2 ms)
ACTION_SCALE = 2.0  # joint velocity (rad/s) per unit action in gymnasium-robotics' kitchen
POS_GAIN = 5.0  # 1/s, fingertip position error -> fingertip velocity
MAX_SPEED = 0.35  # m/s, cap on the commanded fingertip speed
ROT_GAIN = 4.0  # 1/s, orientation error (rad) -> angular velocity
MAX_ANG_SPEED = 1.5  # rad/s, cap on the commanded angular speed
MOVE_SPEED = 0.2  # m/s, fingertip speed cap while dragging an articulated object
MOVE_ANG_SPEED = 0.4  # rad/s, angular speed cap while dragging an articulated object
DLS_DAMPING = 0.05  # damping of the least-squares pseudo-inverse
LIMIT_MARGIN = 0.05  # rad, a joint this close to a limit is frozen when moving into it
NULL_GAIN = 1.0  # 1/s, null-space pull of the arm toward its start posture
GRIPPER_OPEN = 1.0  # finger action that opens the gripper
GRIPPER_CLOSED = -1.0  # finger action that closes it
STANDOFF = 0.1  # m, pre-grasp back-off of the fingertips along the gripper's pointing axis
STANDOFF_TOL = 0.025  # m, fingertip error at which the standoff waypoint is reached
APPROACH_TOL = 0.012  # m, fingertip depth error (along the pointing axis) at the grasp point
APPROACH_SIDE_TOL = 0.02  # m, sideways fingertip error allowed at the grasp point
APPROACH_LEAD = 0.02  # m, lead of the approach target along the pointing axis (its pace)
ROT_TOL = 0.15  # rad, orientation error at which a waypoint's attitude is reached
WAYPOINT_MAX_STEPS = 30  # agent steps after which the standoff / approach is left anyway
CLOSE_STEPS = 4  # agent steps spent closing the gripper
LOST_GRIP_WIDTH = 0.004  # m, both fingers closer than this: the object has slipped out
HINGE_LEAD = 0.15  # rad, carrot lead along a hinge joint
SLIDE_LEAD = 0.045  # m, carrot lead along a slide joint
KETTLE_LIFT = 0.08  # m, how high the kettle is carried above its resting height
KETTLE_PLACE = 0.01  # m, height above its goal at which the kettle is held at the end
CARRY_TOL = 0.03  # m, fingertip error at which the lift and carry waypoints are reached
CARRY_LEAD = 0.025  # m, horizontal lead of the kettle-carrying target (its pace)

# Gripper orientations, site axes as columns (x, y, z): z is the pointing axis and the
# fingers open along y. FORWARD points at the kitchen (+y), fingers spread along world x;
# DOWN points at the floor (-z), fingers spread along world y.
R_FORWARD = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
R_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])


@dataclass(frozen=True)
class _Spec:
    """How one task's object is grasped and moved."""

    body: str  # body the grasp frame is attached to
    site: str  # site whose position at reset, plus ``offset``, is the grasp point
    offset: tuple[float, float, float]  # m, grasp point - site, in the grasp frame's axes
    rot: np.ndarray  # (3, 3) grasp orientation (site axes as columns)
    body_aligned: bool  # ``rot`` is in the body's axes at reset (else in world axes)
    joint: str | None  # joint driven toward ``target`` (None: the kettle, carried)
    target: float = 0.0  # joint value aimed at, past the goal so that success comes early
    turn: bool = True  # turn the gripper with a hinge (else keep its grasp orientation)


SPECS: dict[str, _Spec] = {
    # switch lever between the fingers; swing it left (light_switch -> -0.69)
    "kitchen-light": _Spec(
        "lightswitchroot", "light_site", (0.0, 0.0, 0.0), R_FORWARD, False, "light_switch", -0.7
    ),
    # cabinet handle bar between the fingers, low on the bar; slide it right (-> 0.37)
    "kitchen-slide": _Spec(
        "slidelink", "slide_site", (-0.08, 0.0, 0.0), R_FORWARD, False, "slide_cabinet", 0.44
    ),
    # handle bar deep between the fingers, square to the door; the door swings about the
    # gripper, whose orientation is kept so that a finger comes to push the bar (-> -0.75)
    "kitchen-microwave": _Spec(
        "microdoorroot",
        "microhandle_site",
        (0.0, 0.0, 0.02),
        R_FORWARD,
        True,
        "microwave",
        -1.0,
        turn=False,
    ),
    # bottom-left burner knob bar between the fingers; twist it (knob_Joint_2 -> -0.88)
    "kitchen-burner": _Spec(
        "knob 2", "knob2_site", (0.0, 0.0, -0.005), R_FORWARD, False, "knob_Joint_2", -1.2
    ),
    # kettle handle bar from above, the pads low on it so they wrap under it; carried
    "kitchen-kettle": _Spec("kettleroot", "kettle_site", (0.0, 0.0, 0.035), R_DOWN, False, None),
}


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) of ``angle`` rad about the unit vector ``axis`` (3,)."""
    quat, mat = np.zeros(4), np.zeros(9)
    mujoco.mju_axisAngle2Quat(quat, axis, angle)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


def _clip_norm(v: np.ndarray, limit: float) -> np.ndarray:
    """``v`` scaled down so that its norm is at most ``limit``."""
    norm = float(np.linalg.norm(v))
    return v * (limit / norm) if norm > limit else v


def _leash(error: np.ndarray, axis: np.ndarray, lead: float) -> np.ndarray:
    """``error`` (3,) with its component along the unit ``axis`` (3,) clipped to ``lead``:
    progress along the axis is paced while the rest of the error is corrected at full gain."""
    along = float(error @ axis)
    return error + (np.clip(along, -lead, lead) - along) * axis


def _rot_error(current: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Rotation vector (3,), world frame, taking the frame ``current`` (3, 3) to ``target``."""
    quat, vel = np.zeros(4), np.zeros(3)
    mujoco.mju_mat2Quat(quat, (target @ current.T).ravel())
    mujoco.mju_quat2Vel(vel, quat if quat[0] >= 0 else -quat, 1.0)  # the shorter way round
    return vel


def fingertip_pose(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """The point between the finger pads (3,) and the gripper orientation (3, 3)."""
    site = model.site(EE_SITE).id
    rot = data.site_xmat[site].reshape(3, 3)
    return data.site_xpos[site] + TIP_OFFSET * rot[:, 2], rot


def joint_action(
    model: mujoco.MjModel, data: mujoco.MjData, qvel: np.ndarray, gripper: float
) -> np.ndarray:
    """Kitchen action (9,) that gives the arm the joint velocities ``qvel`` (7,) rad/s.

    Each arm joint is a position servo (gain kp, joint damping d) whose target the kitchen
    sets to ``qpos + ACTION_SCALE * action * KITCHEN_DT``; over one kitchen step it closes
    ``1 - exp(-KITCHEN_DT * kp / d)`` of that gap, and holding against gravity and the other
    bias forces takes a standing gap of ``qfrc_bias / kp``.
    """
    kp = model.actuator_gainprm[:ARM_DOFS, 0]
    tau = model.dof_damping[:ARM_DOFS] / kp
    gap = qvel * KITCHEN_DT / (1.0 - np.exp(-KITCHEN_DT / tau)) + data.qfrc_bias[:ARM_DOFS] / kp
    action = np.empty(9)
    action[:ARM_DOFS] = gap / (ACTION_SCALE * KITCHEN_DT)
    action[ARM_DOFS:] = gripper
    return np.clip(action, -1.0, 1.0)


def servo_action(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    target_pos: np.ndarray,
    target_rot: np.ndarray,
    gripper: float,
    rest_qpos: np.ndarray,
    max_speed: float = MAX_SPEED,
    max_ang_speed: float = MAX_ANG_SPEED,
) -> np.ndarray:
    """Kitchen action (9,) that drives the fingertips toward a pose.

    Args:
        target_pos: (3,) fingertip target, world frame.
        target_rot: (3, 3) gripper orientation target (site axes as columns).
        gripper: finger action, GRIPPER_OPEN or GRIPPER_CLOSED.
        rest_qpos: (7,) arm posture pulled toward in the Jacobian's null space.
        max_speed, max_ang_speed: caps on the commanded fingertip speed (m/s, rad/s).
    """
    site = model.site(EE_SITE).id
    tip, rot = fingertip_pose(model, data)
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, jacr, site)
    jacp += np.cross(jacr.T, tip - data.site_xpos[site]).T  # the fingertip's, not the site's
    jac = np.vstack([jacp[:, :ARM_DOFS], jacr[:, :ARM_DOFS]])  # (6, 7)
    twist = np.concatenate(
        [
            _clip_norm(POS_GAIN * (target_pos - tip), max_speed),
            _clip_norm(ROT_GAIN * _rot_error(rot, target_rot), max_ang_speed),
        ]
    )
    qpos = data.qpos[:ARM_DOFS]
    low, high = model.jnt_range[:ARM_DOFS].T
    free = np.ones(ARM_DOFS)  # 0 for joints frozen at a limit they are pushed into
    for _ in range(ARM_DOFS):
        jac_free = jac * free
        gram = jac_free @ jac_free.T + DLS_DAMPING**2 * np.eye(6)
        pinv = jac_free.T @ np.linalg.inv(gram)  # (7, 6)
        null = np.diag(free) - pinv @ jac_free
        qvel = pinv @ twist + null @ (NULL_GAIN * (rest_qpos - qpos) * free)
        blocked = ((qpos < low + LIMIT_MARGIN) & (qvel < 0)) | (
            (qpos > high - LIMIT_MARGIN) & (qvel > 0)
        )
        if not np.any(blocked & (free > 0)):
            break
        free[blocked] = 0.0
    return joint_action(model, data, qvel, gripper)


class KitchenScriptedExpert:
    """Waypoint expert for one Franka Kitchen task, from the simulator state.

    Args:
        task: one of SCRIPTED_KITCHEN_TASKS, e.g. ``"kitchen-microwave"``.
        noise: std of the Gaussian noise added to each action (then clipped to [-1, 1]).
    """

    def __init__(self, task: str, noise: float = 0.0) -> None:
        if task not in SPECS:
            raise ValueError(
                f"unknown scripted kitchen task {task!r}; known: {list(SCRIPTED_KITCHEN_TASKS)}"
            )
        if not noise >= 0:
            raise ValueError(f"noise must be >= 0, got {noise!r}")
        self.task = task
        self.noise = float(noise)
        self.spec = SPECS[task]
        self.phase = "standoff"
        self._rng = np.random.default_rng(0)
        self._steps = 0
        self._local_pos: np.ndarray | None = None  # set by reset()

    def reset(self, env: Any, seed: int) -> None:
        """Start an episode on a freshly reset ``env`` (maybe wrapped): record the grasp
        frame on the object and the arm's start posture, and seed the action noise."""
        model, data = env.unwrapped.model, env.unwrapped.data
        body = model.body(self.spec.body).id
        body_pos, body_rot = data.xpos[body].copy(), data.xmat[body].reshape(3, 3).copy()
        rot = body_rot @ self.spec.rot if self.spec.body_aligned else self.spec.rot
        grasp = data.site_xpos[model.site(self.spec.site).id] + rot @ np.asarray(self.spec.offset)
        self._local_pos = body_rot.T @ (grasp - body_pos)  # (3,) grasp point, body frame
        self._local_rot = body_rot.T @ rot  # (3, 3) grasp orientation, body frame
        self._rest = data.qpos[:ARM_DOFS].copy()  # (7,)
        self._grip_rot = rot  # (3, 3) gripper orientation when the grasp closed
        self._lift_from = np.zeros(3)  # fingertips when the kettle was grasped
        self._carry_offset = np.zeros(3)  # fingertips - kettle position at the grasp
        self._rng = np.random.default_rng(seed)
        self._enter("standoff")

    def act(self, env: Any, observation: dict) -> np.ndarray:
        """Action (9,) float32 in [-1, 1] for the current simulator state."""
        del observation  # privileged: the simulator state is read directly
        if self._local_pos is None:
            raise RuntimeError("call reset(env, seed) before act()")
        model, data = env.unwrapped.model, env.unwrapped.data
        pos, rot = self._grasp_pose(model, data)
        tip, tip_rot = fingertip_pose(model, data)
        self._steps += 1
        fingers = data.qpos[ARM_DOFS:9]
        if self.phase in ("move", "lift", "carry") and np.all(fingers < LOST_GRIP_WIDTH):
            self._enter("standoff")  # the fingers closed on nothing: grasp again
        gripper, speeds = GRIPPER_CLOSED, (MAX_SPEED, MAX_ANG_SPEED)
        if self.phase in ("standoff", "approach"):
            gripper = GRIPPER_OPEN
            target = self._approach_target(pos, rot, tip, tip_rot)
        elif self.phase == "close":
            target = pos
            if self._steps >= CLOSE_STEPS:
                self._grasped(model, data, tip, rot)
        elif self.phase == "move":
            target, rot = self._advanced(model, data, pos, rot)
            speeds = (MOVE_SPEED, MOVE_ANG_SPEED)
        else:  # the kettle's lift, carry and place
            target, rot = self._carry_target(tip), self._grip_rot
        action = servo_action(model, data, target, rot, gripper, self._rest, *speeds)
        if self.noise > 0:
            action = action + self._rng.normal(0.0, self.noise, size=action.shape)
        return np.clip(action, -1.0, 1.0).astype(np.float32)

    def _enter(self, phase: str) -> None:
        self.phase, self._steps = phase, 0

    def _grasp_pose(self, model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, ...]:
        """Grasp point (3,) and orientation (3, 3) on the object as it is now."""
        body = model.body(self.spec.body).id
        rot = data.xmat[body].reshape(3, 3)
        return data.xpos[body] + rot @ self._local_pos, rot @ self._local_rot

    def _approach_target(
        self, pos: np.ndarray, rot: np.ndarray, tip: np.ndarray, tip_rot: np.ndarray
    ) -> np.ndarray:
        """Fingertip target (3,) of the standoff / approach waypoints; moves on when reached."""
        standoff = self.phase == "standoff"
        waypoint = pos - (STANDOFF if standoff else 0.0) * rot[:, 2]
        error = waypoint - tip
        depth = abs(float(error @ rot[:, 2]))
        side = float(np.linalg.norm(error - (error @ rot[:, 2]) * rot[:, 2]))
        reached = (
            np.linalg.norm(error) < STANDOFF_TOL
            if standoff
            else depth < APPROACH_TOL and side < APPROACH_SIDE_TOL
        )
        aligned = np.linalg.norm(_rot_error(tip_rot, rot)) < ROT_TOL
        if (reached and aligned) or self._steps > WAYPOINT_MAX_STEPS:
            self._enter("approach" if standoff else "close")
        if self.phase == "approach":  # slide in along the pointing axis, kept centred
            return tip + _leash(waypoint - tip, rot[:, 2], APPROACH_LEAD)
        return waypoint

    def _grasped(
        self, model: mujoco.MjModel, data: mujoco.MjData, tip: np.ndarray, rot: np.ndarray
    ) -> None:
        """The gripper has closed: start moving the object."""
        self._grip_rot = rot.copy()
        if self.spec.joint is not None:
            self._enter("move")
            return
        self._lift_from = tip.copy()
        self._carry_offset = tip - data.xpos[model.body(self.spec.body).id]
        self._enter("lift")

    def _advanced(
        self, model: mujoco.MjModel, data: mujoco.MjData, pos: np.ndarray, rot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The grasp pose (3,), (3, 3) moved a carrot's lead along the object's joint."""
        joint = model.joint(self.spec.joint).id
        remaining = self.spec.target - data.qpos[model.jnt_qposadr[joint]]
        axis, anchor = data.xaxis[joint], data.xanchor[joint]
        if model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_SLIDE:
            return pos + axis * np.clip(remaining, -SLIDE_LEAD, SLIDE_LEAD), rot
        turn = _axis_angle(axis, float(np.clip(remaining, -HINGE_LEAD, HINGE_LEAD)))
        return anchor + turn @ (pos - anchor), (turn @ rot) if self.spec.turn else self._grip_rot

    def _carry_target(self, tip: np.ndarray) -> np.ndarray:
        """Fingertip target (3,) while lifting, carrying and placing the kettle."""
        goal = OBS_ELEMENT_GOALS["kettle"][:3] + self._carry_offset  # fingertips at the goal
        waypoint = {
            "lift": self._lift_from + np.array([0.0, 0.0, KETTLE_LIFT]),
            "carry": goal + np.array([0.0, 0.0, KETTLE_LIFT]),
            "place": goal + np.array([0.0, 0.0, KETTLE_PLACE]),
        }[self.phase]
        if self.phase != "place" and np.linalg.norm(waypoint - tip) < CARRY_TOL:
            self._enter("carry" if self.phase == "lift" else "place")
        # horizontal progress on a short leash, the height held at full gain
        error = waypoint - tip
        heading = np.array([error[0], error[1], 0.0])
        return tip + _leash(error, heading / max(float(np.linalg.norm(heading)), 1e-9), CARRY_LEAD)
