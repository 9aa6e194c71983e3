"""Delay compensation of the measurement system: a Smith predictor over the sensing latency.

The measurement system (``sensors.MeasurementSystem``) gives the controller the state as it
was ``latency_ticks`` control ticks and one physics step ago (the reading's latency, and
MuJoCo's ``sensordata`` being computed at the start of the step just taken).  A loop whose
feedback acts on that state loses phase as the latency grows: at 30 kg the walk falls from
6 ms on, the swing knee's feedback being the first to go unstable.  The predictor carries
the delayed estimate forward to the present through the controller's own model of the
robot and the commands it has sent since, as a Smith predictor does, over ``ticks`` control
ticks plus that physics step: ``SensorConfig.compensated_latency_s`` rounded to whole ticks,
by default the modelled latency itself (on hardware, whose readings arrive late already,
the modelled latency is 0 and the compensated one the robot's measured latency).

1. every tick it records the command that was applied during the physics steps just taken
   (``MjData.ctrl`` of the robot: on hardware, the command the controller last sent) in a
   ring buffer of ``ticks + 1`` rows;
2. from the delayed estimate (measured coordinates and estimated velocities, the model's
   whole ``qpos`` / ``qvel``) it runs ``mj_step`` on its own ``MjData``: one physics step
   with the command applied when the reading was taken, then ``substeps`` steps with each
   later command, ``ticks x substeps + 1`` steps in all, each from a cold solver
   start (``qacc_warmstart`` zeroed first, so that a prediction depends on nothing but
   its inputs);
3. the result replaces what the controller sees (``MeasurementSystem.q`` / ``qd``); the
   estimator's own state is not touched.  A prediction that diverges (a non-finite
   coordinate or a MuJoCo instability warning) is not used: the controller sees the
   delayed estimate that tick.

The model is a copy, taken when the controller is built, of the robot it was built for,
constraints and contacts on and sensors off: the nominal robot, so a payload, softer strings
or other floor friction make the prediction wrong, as they would on hardware.  The foot
switches are not predicted.  ``_native.c`` (``predict``) runs the same steps bit for bit.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from tendon_walker_env.sim.model import INSTABILITY_WARNINGS


class DelayPredictor:
    """The state now, predicted from the delayed estimate and the commands sent since.

    Args:
        model: The robot the controller was built for (copied; later changes to it, such as
            domain randomisation, do not reach the prediction).
        ticks: Control ticks to predict over (besides the one physics step).
        substeps: Physics steps per control tick (``ControllerConfig.control_substeps``).
        qpos_adr, dof_adr: Addresses in ``qpos`` / ``qvel`` of the measured coordinates, in
            ``sensors.POSITION_JOINTS`` order (they must cover the whole state).

    Raises:
        ValueError: if the measured coordinates do not cover the model's whole state.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        ticks: int,
        substeps: int,
        qpos_adr: np.ndarray,
        dof_adr: np.ndarray,
    ) -> None:
        if sorted(np.asarray(qpos_adr).tolist()) != list(range(model.nq)) or sorted(
            np.asarray(dof_adr).tolist()
        ) != list(range(model.nv)):
            raise ValueError(
                "delay compensation needs the measured coordinates to be the model's whole "
                f"state (nq={model.nq}, nv={model.nv}); they are qpos {list(qpos_adr)}, "
                f"qvel {list(dof_adr)}"
            )
        self.model = copy.deepcopy(model)
        self.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        self.data = mujoco.MjData(self.model)
        self.ticks = int(ticks)
        self.substeps = int(substeps)
        self.depth = self.ticks + 1
        self.qpos_adr = np.asarray(qpos_adr)
        self.dof_adr = np.asarray(dof_adr)
        self.commands = np.zeros((self.depth, model.nu))
        """Ring buffer of the applied commands, one row per tick (row ``head``: this tick's)."""
        self.head = 0
        self._command_rows = list(self.commands)
        self._warnings = np.array(INSTABILITY_WARNINGS)

    @property
    def physics_steps(self) -> int:
        """Physics steps per prediction: ``ticks x substeps + 1``."""
        return self.ticks * self.substeps + 1

    def reset(self, data: mujoco.MjData) -> None:
        """Start a walk: every recorded command is ``data.ctrl``'s (the command at rest)."""
        self.commands[:] = data.ctrl
        self.head = 0

    def predict(self, data: mujoco.MjData, q: np.ndarray, qd: np.ndarray) -> None:
        """Record ``data.ctrl`` in the next row, then overwrite ``q`` / ``qd`` (the delayed
        estimate) with the predicted present state."""
        depth = self.depth
        head = self.head + 1
        if head == depth:
            head = 0
        self.head = head
        self._command_rows[head][:] = data.ctrl
        m, d = self.model, self.data
        d.qpos[self.qpos_adr] = q
        d.qvel[self.dof_adr] = qd
        d.qacc_warmstart[:] = 0.0
        warnings_before = int(d.warning.number[self._warnings].sum())
        row = head + 1
        if row == depth:
            row = 0
        steps = 1  # the rest of the tick the reading was taken in
        for _ in range(depth):
            d.ctrl[:] = self._command_rows[row]
            for _ in range(steps):
                mujoco.mj_step(m, d)
            steps = self.substeps
            row += 1
            if row == depth:
                row = 0
        if int(d.warning.number[self._warnings].sum()) != warnings_before:
            return
        qpos, qvel = d.qpos, d.qvel
        if not (np.isfinite(qpos).all() and np.isfinite(qvel).all()):
            return
        q[:] = qpos[self.qpos_adr]
        qd[:] = qvel[self.dof_adr]
