"""The one builder of the tick: reads a run config and returns the loop's stages.

Every per-tick stage of :mod:`sim_core.loop.tick`, and every rule of a run stepped with it, is
built here and nowhere else, each from its own config section and the loop period
``period_s`` (the run config's ``loop.period_s``, validated once by its section):

- the load source (:meth:`~LoopBuilder.load_source`): the specimen's parts, the gust,
  ``balance``;
- the model stage (:meth:`~LoopBuilder.model`): the model's parts (or an artifact), ``model``,
  ``faults``, the assumed platform's per-axis delays (prediction, synchronisation watchdog);
- the setpoint stage (:meth:`~LoopBuilder.setpoints`): ``guard``, the platform's envelope,
  ``compensation``, ``faults``;
- the platform stage (:meth:`~LoopBuilder.platform`): ``platform``, ``hold``, ``tracking``;
- the supervisor (:meth:`~LoopBuilder.supervisor`): ``supervisor``.

The offline loop (:class:`sim_core.studies.hybrid_loop.HybridLoop`) builds all of them; a ROS
node builds its own; the replay builds the model and setpoint stages. Nothing else reads the
run config to build a stage, so a servo's delay walks from the YAML through
:class:`~sim_core.loop.compensation.config.CompensationConfig` (what the compensator assumes) and
:class:`~sim_core.loop.platform_config.PlatformConfig` (the true rig) to this builder and into the
stages.

**Per axis.** Each axis (heave, pitch) has its own assumed delay ``n_a`` in loop periods: the
model-side prediction targets each axis ``n_a + 1`` periods ahead, the synchronisation watchdog
compares each axis with the setpoint sent ``n_a + 1`` ticks before, and a feedforward profile is
played ahead by each axis's ``(n_a + 1) period_s``.
"""

from __future__ import annotations

from sim_core.aero.gusts import GustField
from sim_core.hybrid.model_stage import ModelStage
from sim_core.hybrid.setpoint_stage import SetpointStage
from sim_core.hybrid.specimen import specimen_parts, still_air
from sim_core.loop.assumed_platform import AssumedPlatform
from sim_core.loop.compensation.command import CommandCompensator
from sim_core.loop.compensation.prediction import PredictiveModel
from sim_core.loop.load_source import LoadSourceKernel
from sim_core.loop.setpoints import SetpointConfig
from sim_core.loop.substructure import ModelKernel, load_substructure, substructure_model
from sim_core.model.assembly import (
    ACCELERATIONS,
    MOTION,
    RATES,
    ROOT_LOADS,
    Parts,
    build_parts,
    platform_wing,
)
from sim_core.model.statespace import discretize
from sim_core.model.washout import heave_washout
from sim_core.run.faults import FaultInjector
from sim_core.run.fidelity import FidelityEstimator, FidelityPorts
from sim_core.run.guard import SetpointGuard
from sim_core.run.platform_stage import PlatformStage
from sim_core.run.policy import RunPolicy
from sim_core.run.supervisor import RunSupervisor
from sim_core.run.sync_watchdog import SyncWatchdog
from sim_core.run.watchdog import DivergenceWatchdog
from sim_core.run_config import RunConfig

PerAxis = tuple[int, int]


class LoopBuilder:
    """The stages of one run config (module docstring); parts are built once, when first needed.

    ``parts``: the model's own wing and aircraft (default: built from the config);
    ``specimen_parts``: the wing in the tunnel, what the load source simulates (default: the
    model's); ``policy``: the rules of the run (default: the config's sections).
    """

    def __init__(
        self,
        config: RunConfig,
        parts: Parts | None = None,
        *,
        specimen_parts: Parts | None = None,
        policy: RunPolicy | None = None,
    ) -> None:
        self.config = config
        self.period_s = config.loop.period_s
        self.policy = policy or RunPolicy(
            config.supervisor, config.guard, config.hold, config.tracking
        )
        """The rules of the run: the config's sections, as the nodes of a ROS run take them."""
        self._parts = parts
        self._specimen_parts = specimen_parts
        compensation = config.compensation
        self.assumed: AssumedPlatform = compensation.assumed(config.platform)
        """What the compensator believes of the platform, per axis."""
        self.leads_ahead = compensation.enabled and compensation.delay != "none"
        """Whether the loop aims ahead by the assumed delay (any delay scheme)."""

    # --- what the config says, per axis ---------------------------------------------------------

    @property
    def parts(self) -> Parts:
        """The model's parts (built on first use)."""
        if self._parts is None:
            self._parts = build_parts(self.config)
        return self._parts

    @property
    def specimen_parts(self) -> Parts:
        """The specimen's parts: the wing in the simulated tunnel, from the config's
        ``specimen`` section (:mod:`sim_core.hybrid.specimen`) unless given."""
        if self._specimen_parts is None:
            self._specimen_parts = (
                self.parts if self.config.specimen.is_model else specimen_parts(self.config)
            )
        return self._specimen_parts

    def delay_periods(self) -> PerAxis:
        """Each axis's assumed delay in whole loop periods (heave, pitch)."""
        h, p = (round(axis.delay_s / self.period_s) for axis in self.assumed.axes())
        return h, p

    def lead_periods(self) -> PerAxis:
        """Per axis, how many ticks before ``t_k`` the setpoint aiming at ``t_k`` is sent: the
        assumed delay plus the tick's own period when the loop aims ahead, else one period."""
        if not self.leads_ahead:
            return 1, 1
        h, p = self.delay_periods()
        return h + 1, p + 1

    def profile_lead_s(self) -> tuple[float, float]:
        """How far ahead each axis of a feedforward profile is played so that the platform
        reaches each sample on time: the assumed delay plus the tick's period (a target sent at
        ``t_k`` is reached at ``t_(k+1)`` by a delay-free platform), 0 with the compensation
        off. The servo is inverted downstream by the command stage, as in feedback."""
        if not self.leads_ahead:
            return 0.0, 0.0
        h, p = self.lead_periods()
        return h * self.period_s, p * self.period_s

    def gust(self) -> GustField:
        """The gust of the config at its flight speed (a new field for each consumer)."""
        return GustField(self.config.gust, self.config.flight.speed_m_s)

    def faults(self) -> FaultInjector:
        return FaultInjector(self.config.faults, self.period_s)

    # --- the stages ------------------------------------------------------------------------------

    def load_source(self, *, wind_off: bool = False) -> LoadSourceKernel:
        """The simulated tunnel and balance: the specimen in the gust; with ``wind_off`` the
        tunnel's fan is off (the specimen in still air, :func:`sim_core.hybrid.specimen.still_air`:
        a wind-off record)."""
        parts = still_air(self.specimen_parts) if wind_off else self.specimen_parts
        return LoadSourceKernel(parts, self.gust(), self.config.balance, self.period_s)

    def model_kernel(self, artifact_path: str | None = None) -> ModelKernel:
        """The bare numerical substructure (the config's, or a saved artifact)."""
        model_options = self.config.model
        if artifact_path:
            model = load_substructure(artifact_path)
            tail_offset = float(model.metadata.get("tail_gust_offset_m", 0.0))
        else:
            model = substructure_model(self.parts)
            tail_offset = float(self.parts.tail.gust_offset_m)
        # The washout's load correction is the test wing's (config), whatever the artifact.
        washout = heave_washout(self.parts) if model_options.heave_washout_s else None
        return ModelKernel(
            model,
            self.gust(),
            self.period_s,
            tail_offset_m=tail_offset,
            washout=washout,
            state_bound=model_options.state_bound,
        )

    def prediction(self) -> PredictiveModel | None:
        """The model-side prediction, when the compensation asks for it."""
        compensation = self.config.compensation
        if not (compensation.enabled and compensation.delay == "model_prediction"):
            return None
        return PredictiveModel(
            self.parts,
            self.gust(),
            self.period_s,
            self.delay_periods(),
            heave_washout_s=self.config.model.heave_washout_s,
            state_bound=self.config.model.state_bound,
        )

    def sync_watchdog(self) -> SyncWatchdog:
        """The synchronisation watchdog of the closed loop (built with compensation or not)."""
        return SyncWatchdog(self.period_s, self.lead_periods())

    def fidelity(self, prediction: PredictiveModel | None) -> FidelityEstimator:
        """The run's fidelity estimator, on the model's own wing (and the prediction's aircraft
        model when there is one)."""
        kinematics = (*MOTION, *RATES, *ACCELERATIONS)
        if prediction is not None:
            wing, aircraft = prediction.wing_model, prediction.aircraft_model
            horizon = max(prediction.delay_periods) + 1
            loads = tuple(aircraft.input_index(ROOT_LOADS))
            rows = tuple(aircraft.output_index(kinematics))
        else:
            wing = discretize(platform_wing(self.parts), self.period_s, method="foh")
            aircraft, horizon, loads, rows = None, 1, (), ()
        ports = FidelityPorts(
            wing_motion=tuple(wing.input_index(kinematics)),
            wing_moment=wing.output_index(("moment_x_nm",))[0],
            aircraft_loads=loads,
            aircraft_motion=rows,
        )
        return FidelityEstimator(
            self.config.fidelity,
            wing,
            aircraft,
            ports,
            lead_periods=self.lead_periods(),
            horizon_periods=horizon,
        )

    def model(self, artifact_path: str | None = None, *, subject: str = "model") -> ModelStage:
        """The model stage: the prediction (or the bare kernel), the injected heave target, the
        synchronisation watchdog, the fidelity estimator and the fault latch."""
        prediction = self.prediction()
        kernel = prediction or self.model_kernel(artifact_path)
        divergence = DivergenceWatchdog(subject, self.config.model.state_bound)
        fidelity = self.fidelity(prediction)
        return ModelStage(
            kernel,
            self.sync_watchdog(),
            self.faults(),
            divergence,
            fidelity,
            period_s=self.period_s,
        )

    def command_stage(self) -> CommandCompensator:
        """The command stage of ``compensation``: the inverse of the assumed servo, with the
        extrapolation over the assumed delay when the scheme is ``extrapolation``."""
        limits = self.config.platform.limits()
        return CommandCompensator(self.config.compensation, self.assumed, limits)

    def guard(self, setpoint_config: SetpointConfig | None = None) -> SetpointGuard:
        """The envelope guard (``ConfigError``: a stopping time the envelope cannot keep)."""
        limits = self.config.platform.limits()
        return SetpointGuard(
            setpoint_config or SetpointConfig(), limits, self.period_s, self.policy.guard
        )

    def setpoints(self, setpoint_config: SetpointConfig | None = None) -> SetpointStage:
        """The setpoint stage: the envelope guard, then the command stage."""
        return SetpointStage(self.guard(setpoint_config), self.command_stage(), self.faults())

    def platform(self, *, subject: str = "setpoint") -> PlatformStage:
        """The simulated platform with its command hold and following-error watchdog."""
        policy = self.policy
        return PlatformStage(
            self.config.platform, self.period_s, policy.hold, policy.tracking, subject=subject
        )

    def supervisor(self, faults: FaultInjector | None = None) -> RunSupervisor:
        """The run's state machine (the offline loop's; on ROS the supervisor node's)."""
        return RunSupervisor(self.policy.supervisor, faults or self.faults())
