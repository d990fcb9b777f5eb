"""The ``sim`` backend: a MuJoCo cell with a physical cable.

The scene (:mod:`runtime.sim.scene`) is built from the cell and the job on
:meth:`~runtime.backends.base.Backend.open`; each tick applies the commanded joint
positions through the arms' PD servos (velocity feed-forward from the commanded
positions' differences), the commanded openings through the jaws' position servos,
and steps the physics ``round(tick / timestep)`` times.

What it reports is what a real cell reports: joint positions, velocities and
link-side joint torques (as a joint torque sensor measures them), the opening of
each gripper and the force of its jaws, and the taxel map of each gripper's first
pad (its model from the cell's ``controllers.tactile.pad``; the pad's x along the
cable, y up). The ground truth a real cell
cannot measure goes into :attr:`Feedback.truth`, for reports and tests only:
``cable_work`` (the cable's nodes in the work frame, from the anchor), ``tension_N``
(the cable's tension at its fixed end), ``grip_force_N`` (per arm: the contact force
between the gripper and the cable), ``grip_vector_N`` (per arm: the cable's force on
the gripper, base axes), ``holding`` (per arm: the cable touches both fingers, or the
cage), ``tactile`` (per arm: the contact points on the gripper's pads, in the
tool frame) and ``cable_dir`` (per arm: the unit vector along the cable at the
gripper, towards its anchor, base axes).

Example::

    with SimBackend(job, seed=3) as sim:
        run = execute(program, sim)
        sim.settle()
        cable = sim.cable_work()
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import cells
from compiler.errors import SimError
from compiler.jobs import BoardJob, PathJob
from controllers.tactile import TaxelArray
from runtime.backends.base import Backend, Command, Feedback
from runtime.control import controller_config
from runtime.sim.scene import Scene, build_scene

__all__ = ["CABLE_DIR_M", "SimBackend"]

CABLE_DIR_M = 0.02
"""Over how much of the cable its direction at a gripper is taken [m]."""


@dataclass
class _Grip:
    """One gripper's contacts with the cable at one instant."""

    force_N: float = 0.0  # the sum of the contact forces' magnitudes [N]
    vector_N: np.ndarray = field(default_factory=lambda: np.zeros(3))  # on the gripper, world
    pads: set[int] = field(default_factory=set)  # geoms touched
    points: list[list[float]] = field(default_factory=list)  # tool frame [m]
    taxel_points: list[tuple[float, float]] = field(default_factory=list)  # sensor pad [m]
    taxel_forces: list[float] = field(default_factory=list)  # normal forces [N]

    def holds(self, sides: Sequence[frozenset[int]]) -> bool:
        """Whether the cable is held: it touches both fingers, or any bar of a cage."""
        return bool(self.pads) and all(self.pads & side for side in sides)


class SimBackend(Backend):
    """A simulated cell.

    Args:
        job: the job whose scene to build (its cell, fixtures and cable).
        cell: the job's cell (loaded by name when ``None``).
        seed: the seed of the cable's start state.
        rate_hz: the program's rate [Hz] (one tick per command); the cell's when
            ``None``.
        scene: a scene built already (``job`` and ``seed`` are then only names).
        video: write an MP4 of the run here (rendered offscreen).
        fps: frames per second of the video.
        size: the video's (width, height) in pixels.
        **kwargs: :class:`~runtime.backends.base.Backend`'s arguments.
    """

    name = "sim"
    default_timeout_s = 30.0  # a tick is computed, not awaited: no real deadline

    def __init__(
        self,
        job: BoardJob | PathJob,
        cell: cells.Cell | None = None,
        *,
        seed: int = 0,
        rate_hz: float | None = None,
        scene: Scene | None = None,
        video: str | os.PathLike[str] | None = None,
        fps: float = 15.0,
        size: tuple[int, int] = (640, 360),
        **kwargs: Any,
    ) -> None:
        self.job = job
        self.cell = cells.load(job.cell) if cell is None else cell
        self.seed = int(seed)
        self.scene = scene if scene is not None else build_scene(job, self.cell, seed=self.seed)
        super().__init__(arms={a: len(h.joints) for a, h in self.scene.arms.items()}, **kwargs)
        rate = (
            float(self.cell.section("robot").get("rate_hz", 250.0)) if rate_hz is None else rate_hz
        )
        self.rate_hz = float(rate)
        self.video = None if video is None else Path(video)
        self.fps = float(fps)
        self.size = size
        self.sim_time_s = 0.0
        self.wall_time_s = 0.0
        self.max_tension_N = 0.0
        self.cable_initial_work: np.ndarray | None = None
        self._m: Any = None
        self._d: Any = None
        self._writer: Any = None
        self._renderer: Any = None
        self._camera: Any = None
        self._next_frame = 0.0
        self._q_prev: dict[str, np.ndarray] = {}
        self.on_tick: Callable[[float], None] | None = None
        """Called every 50 ticks with the simulated time [s] (a progress bar)."""
        self.grip_log: list[
            tuple[int, dict[str, np.ndarray], dict[str, bool], dict[str, np.ndarray]]
        ] = []
        """Per command: its tick, each gripper's force from the cable (world axes)
        [N], whether it holds the cable, and the direction the cable leaves the
        gripper in towards its anchor (a unit vector, world axes; ground truth, for
        the report)."""

    # -- lifecycle ------------------------------------------------------------------

    def _open_internal(self) -> None:
        import mujoco

        started = time.perf_counter()
        try:
            self._m = mujoco.MjModel.from_xml_string(self.scene.xml)
        except ValueError as exc:
            raise SimError(f"job {self.job.id}: the scene does not compile: {exc}") from exc
        self._d = mujoco.MjData(self._m)
        m, d = self._m, self._d
        tick = 1.0 / self.rate_hz
        self._substeps = max(1, round(tick / m.opt.timestep))
        if abs(self._substeps * m.opt.timestep - tick) > 1e-9:
            raise SimError(
                f"cell {self.cell.name}: the program's tick {tick:g} s is not a whole number "
                f"of simulation steps of {m.opt.timestep:g} s",
                field="sim.timestep_s",
            )
        self._jnt = {}
        self._preload = {}
        self._dof = {}
        self._act = {}
        self._jaw_q = {}
        self._jaw_act = {}
        for arm, h in self.scene.arms.items():
            self._jnt[arm] = np.array([m.joint(j).qposadr[0] for j in h.joints])
            self._dof[arm] = np.array([m.joint(j).dofadr[0] for j in h.joints])
            self._act[arm] = np.array([m.actuator(a).id for a in h.actuators])
            self._jaw_q[arm] = np.array([m.joint(j).qposadr[0] for j in h.jaws])
            self._jaw_act[arm] = np.array([m.actuator(a).id for a in h.jaw_actuators])
            act = m.actuator(h.jaw_actuators[0])
            # the set-point beyond the stop at which the jaw servo presses with full force
            self._preload[arm] = float(act.forcerange[1] / act.gainprm[0])
            q = self.scene.q_home[arm]
            d.qpos[self._jnt[arm]] = q
            d.ctrl[self._act[arm]] = q
            self._q_prev[arm] = q.copy()
            self._set_jaws(arm, math.inf)
            d.qpos[self._jaw_q[arm]] = d.ctrl[self._jaw_act[arm]]
        # geom ids of each gripper's contact surfaces
        # the geoms of each finger (a cage holds the cable with any of its bars)
        self._sides: dict[str, list[frozenset[int]]] = {}
        for arm, h in self.scene.arms.items():
            jaws = [frozenset(m.geom(g).id for g in h.pads if f"_{s}" in g[-2:]) for s in "ab"]
            fingers = h.min_half_width_m == 0.0 and all(jaws)
            self._sides[arm] = jaws if fingers else [frozenset(m.geom(g).id for g in h.pads)]
        self._pad_ids = {
            arm: np.array([m.geom(g).id for g in h.pads]) for arm, h in self.scene.arms.items()
        }
        self._kff = {a: self.scene.kv[a] / self.scene.kp[a] for a in self.scene.arms}
        self._rne = np.zeros(m.nv)
        # each gripper's first pad carries the tactile array (its model from the cell)
        pad = controller_config(self.cell).pad
        self._taxels = {a: TaxelArray(pad) for a in self.scene.arms}
        mujoco.mj_forward(m, d)
        # let the cable come to rest on the board before anything moves
        for _ in range(round(0.3 / m.opt.timestep)):
            mujoco.mj_step(m, d)
        self._check_finite()
        self.cable_initial_work = self.cable_work()
        if self.video is not None:
            self._start_video()
        self.wall_time_s += time.perf_counter() - started

    def _close_internal(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- ticks ------------------------------------------------------------------------

    def _set_jaws(self, arm: str, opening: float) -> None:
        h = self.scene.arms[arm]
        rng = self._m.jnt_range[self._m.joint(h.jaws[0]).id]
        half = 0.5 * (opening + h.opening_offset_m)
        if h.min_half_width_m > 0.0 and half <= h.min_half_width_m + 1e-6:
            # a cage closes onto its stop and is held there with the gripper's force
            target = h.min_half_width_m - self._preload[arm]
        else:
            target = float(np.clip(half, rng[0], rng[1]))
        self._d.ctrl[self._jaw_act[arm]] = target

    def _state_internal(self) -> Feedback | None:
        return self._feedback(-1)

    def _step_internal(self, command: Command, timeout_s: float) -> Feedback | None:
        import mujoco

        started = time.perf_counter()
        m, d = self._m, self._d
        dt = 1.0 / self.rate_hz
        for arm, q in command.q.items():
            qd_ref = (q - self._q_prev[arm]) / dt
            d.ctrl[self._act[arm]] = q + self._kff[arm] * qd_ref
            self._q_prev[arm] = np.array(q)
            self._set_jaws(arm, command.gripper[arm])
        for _ in range(self._substeps):
            mujoco.mj_step(m, d)
        self.sim_time_s += self._substeps * m.opt.timestep
        self._check_finite(command.tick)
        feedback = self._feedback(command.tick)
        assert feedback.truth is not None
        self.grip_log.append(
            (
                command.tick,
                feedback.truth["grip_vector_N"],
                feedback.truth["holding"],
                feedback.truth["cable_dir"],
            )
        )
        tension = float(feedback.truth["tension_N"])
        self.max_tension_N = max(self.max_tension_N, tension)
        if self._writer is not None and self.sim_time_s + 1e-9 >= self._next_frame:
            self._frame()
        if self.on_tick is not None and command.tick % 50 == 0:
            self.on_tick(self.sim_time_s)
        self.wall_time_s += time.perf_counter() - started
        return feedback

    def place(self, q: dict[str, np.ndarray]) -> None:
        """Put the arms at joint positions [rad] before a program (jogging the robot there).

        Only before the first command: the grippers stay open and the cable is not
        touched unless an arm is placed on it.
        """
        import mujoco

        self._require_open()
        if self._last_command is not None:
            raise SimError("place() is for the start, before the first command")
        m, d = self._m, self._d
        for arm, value in q.items():
            target = np.asarray(value, dtype=float)
            d.qpos[self._jnt[arm]] = target
            d.qvel[self._dof[arm]] = 0.0
            d.ctrl[self._act[arm]] = target
            self._q_prev[arm] = target.copy()
        mujoco.mj_forward(m, d)

    def settle(self, seconds: float | None = None) -> None:
        """Open every gripper and let the cable come to rest (after the program)."""
        import mujoco

        started = time.perf_counter()
        self._require_open()
        m, d = self._m, self._d
        for arm in self.scene.arms:
            self._set_jaws(arm, math.inf)
            d.ctrl[self._act[arm]] = self._q_prev[arm]
        span = self.scene.params.settle_s if seconds is None else float(seconds)
        for _ in range(round(span / m.opt.timestep)):
            mujoco.mj_step(m, d)
            self.sim_time_s += m.opt.timestep
            if self._writer is not None and self.sim_time_s + 1e-9 >= self._next_frame:
                self._frame()
        self._check_finite()
        self.wall_time_s += time.perf_counter() - started

    # -- what the backend reports ------------------------------------------------------

    def _check_finite(self, tick: int | None = None) -> None:
        import mujoco

        d = self._d
        # MuJoCo resets a state that went bad and counts a warning: that is divergence
        bad = sum(
            int(d.warning[w].number)
            for w in (
                mujoco.mjtWarning.mjWARN_BADQPOS,
                mujoco.mjtWarning.mjWARN_BADQVEL,
                mujoco.mjtWarning.mjWARN_BADQACC,
            )
        )
        if bad or not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise SimError(f"job {self.job.id}: the simulation diverged (tick {tick})")

    def cable_work(self) -> np.ndarray:
        """The cable's nodes in the work frame [m], (N, 3), from the anchor."""
        if self._d is None:
            raise SimError("the simulation is not built yet; open() the backend first")
        return self.scene.to_work(np.array(self._d.flexvert_xpos))

    def _contacts(self) -> tuple[dict[str, _Grip], float]:
        """Per arm: the gripper's contacts with the cable; the tension at the fixed end."""
        import mujoco

        m, d = self._m, self._d
        grips = {a: _Grip() for a in self.scene.arms}
        if d.ncon:
            geoms = np.asarray(d.contact.geom)  # (ncon, 2)
            flex = np.asarray(d.contact.flex)  # (ncon, 2)
            on_cable = np.any(flex >= 0, axis=1)
            f6 = np.zeros(6)
            for arm, pads in self._pad_ids.items():
                hits = np.flatnonzero(on_cable & np.any(np.isin(geoms, pads), axis=1))
                if not hits.size:
                    continue
                grip = grips[arm]
                site = d.site(self.scene.arms[arm].tcp_site)
                R = np.array(site.xmat).reshape(3, 3)
                sensor = pads[0]
                for i in hits:
                    mujoco.mj_contactForce(m, d, int(i), f6)
                    frame = np.array(d.contact.frame[i]).reshape(3, 3)
                    f_world = frame.T @ f6[:3]  # on geom[1] from geom[0]
                    pad = int(geoms[i, 0]) if geoms[i, 0] >= 0 else int(geoms[i, 1])
                    on_gripper = f_world if geoms[i, 1] == pad else -f_world
                    grip.force_N += float(np.linalg.norm(f6[:3]))
                    grip.vector_N += on_gripper
                    grip.pads.add(pad)
                    local = (np.array(d.contact.pos[i]) - site.xpos) @ R
                    grip.points.append(local.tolist())
                    if pad == sensor:
                        # the pad's frame: x along the cable, y up (the tool's -z)
                        grip.taxel_points.append((float(local[0]), float(-local[2])))
                        grip.taxel_forces.append(float(abs(f6[0])))
        # the tension at the fixed end: the force of the first edge's constraint
        tension = 0.0
        if d.nefc:
            rows = np.flatnonzero(d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
            if rows.size:
                tension = abs(float(d.efc_force[rows[0]]))
        return grips, tension

    def _anchorward(self, nodes: np.ndarray, arm: str) -> np.ndarray:
        """The unit vector along the cable at an arm's gripper, towards its anchor.

        From the cable's node nearest the tool point to the first node towards the
        anchor at least :data:`CABLE_DIR_M` from it (world axes): the direction the
        cable's tension pulls the gripper in, where it holds the cable (the cable
        need not run through the tool point itself: it may ride low in the fingers).
        """
        tcp = np.array(self._d.site(self.scene.arms[arm].tcp_site).xpos)
        near = int(np.argmin(np.linalg.norm(nodes - tcp, axis=1)))
        k = near
        while k > 0 and np.linalg.norm(nodes[k] - nodes[near]) < CABLE_DIR_M:
            k -= 1
        v = nodes[k] - nodes[near]
        n = float(np.linalg.norm(v))
        return v / n if n > 1e-9 else np.zeros(3)

    def _feedback(self, tick: int) -> Feedback:
        import mujoco

        d = self._d
        # what a joint torque sensor measures on the link side: the torque that moves
        # the links as they moved, less what the environment applied,
        # M(q) qdd + c(q, qd) + g(q) - J^T F (the motor's armature is not in it)
        mujoco.mj_rne(self._m, d, 1, self._rne)
        external = d.qfrc_constraint + d.qfrc_applied
        pushed = np.flatnonzero(np.any(d.xfrc_applied != 0.0, axis=1))
        if pushed.size:  # forces put on bodies (tests, disturbances): at their centres
            external = external.copy()
            for b in pushed:
                f = np.array(d.xfrc_applied[b])
                mujoco.mj_applyFT(self._m, d, f[:3], f[3:], d.xipos[b], int(b), external)
        q, qd, tau, width, grip = {}, {}, {}, {}, {}
        for arm, h in self.scene.arms.items():
            dof = self._dof[arm]
            q[arm] = np.array(d.qpos[self._jnt[arm]])
            qd[arm] = np.array(d.qvel[dof])
            tau[arm] = self._rne[dof] - external[dof]
            half = float(np.mean(d.qpos[self._jaw_q[arm]]))
            width[arm] = max(0.0, 2.0 * half - h.opening_offset_m)
            grip[arm] = float(np.mean(np.abs(d.actuator_force[self._jaw_act[arm]])))
        grips, tension = self._contacts()
        taxels = {}
        for arm, g in grips.items():
            pts = np.array(g.taxel_points, dtype=float).reshape(-1, 2)
            taxels[arm] = self._taxels[arm].values(pts, np.array(g.taxel_forces, dtype=float))
        nodes = np.array(self._d.flexvert_xpos)
        truth = {
            "cable_work": self.scene.to_work(nodes),
            "tension_N": tension,
            "grip_force_N": {a: g.force_N for a, g in grips.items()},
            "grip_vector_N": {a: g.vector_N.copy() for a, g in grips.items()},
            "holding": {a: g.holds(self._sides[a]) for a, g in grips.items()},
            "tactile": {a: g.points for a, g in grips.items()},
            "cable_dir": {a: self._anchorward(nodes, a) for a in grips},
        }
        return Feedback(
            tick=tick,
            timestamp=self.sim_time_s,
            q=q,
            qd=qd,
            tau=tau,
            gripper_width=width,
            gripper_force=grip,
            truth=truth,
            tactile=taxels,
        )

    # -- video ------------------------------------------------------------------------------

    def _start_video(self) -> None:
        import imageio.v2 as imageio
        import mujoco

        assert self.video is not None
        self.video.parent.mkdir(parents=True, exist_ok=True)
        width, height = self.size
        self._renderer = mujoco.Renderer(self._m, height, width)
        cam = mujoco.MjvCamera()
        centre = self.scene.to_base(np.mean(self.scene.cable_start_work, axis=0))
        fixtures = [f.xyz for f in self.scene.fixtures]
        if fixtures:
            centre = self.scene.to_base(np.mean(fixtures, axis=0))
        cam.lookat[:] = [centre[0], centre[1], centre[2] + 0.05]
        cam.distance = 0.95
        cam.azimuth = 180.0  # from in front of the robot, looking back at it
        cam.elevation = -62.0
        self._camera = cam
        self._tmp_video = self.video.with_name(f".{self.video.name}.part.mp4")
        self._writer = imageio.get_writer(
            str(self._tmp_video), fps=self.fps, codec="libx264", quality=7, macro_block_size=8
        )
        self._frame()

    def _frame(self) -> None:
        self._renderer.update_scene(self._d, self._camera)
        self._writer.append_data(self._renderer.render())
        self._next_frame += 1.0 / self.fps

    def finish_video(self) -> Path | None:
        """Close the video and move it into place; its path, or ``None`` without one."""
        if self._writer is None or self.video is None:
            return None
        self._writer.close()
        self._writer = None
        os.replace(self._tmp_video, self.video)
        return self.video
