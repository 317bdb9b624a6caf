"""HubEV: torque allocation of a four-wheel hub-motor EV as a Gymnasium environment.

The environment wraps the closed loop of :mod:`hubev_gym.simulation` (plant, road, driver, 2-DOF
reference and the incremental yaw-moment MPC); the **action is the allocation stage**: four wheel
torques for the driver's F_x and the MPC's ΔM_z. One step is one control period (10 ms, ten 1 ms
plant sub-steps).

## Action space (``action_mode``, :mod:`hubev_gym.actions`)

| mode | space | meaning |
|------|-------|---------|
| ``absolute`` (default) | Box(−1, 1, (4,), float32) | T_i = a_i T_lim,i(ω_i), fl, fr, rl, rr |
| ``residual`` | Box(−1, 1, (4,), float32) | T = T_base + a r T_lim, base = ``residual_base`` |
| ``nullspace`` | Box(−1, 1, (2,), float32) | u_ln + N(δ_f) z: always meets F_x and ΔM_z |
| ``axle_split`` | Box(−1, 1, (2,), float32) | rear-axle shares of F_x and ΔM_z: meets both |
| ``pattern`` | Box(−1, 1, (3,), float32) | on/off pattern (a_0) + axle split: off motors at 0 |

``residual_deadband`` d (default 0) maps |a_i| < d to exactly the base torque in ``residual``.
The entries are named in ``env.unwrapped.action_names`` and their scales in ``action_units``
(beside ``observation_names``):

==============  ====================================================  ===================================
mode            ``action_names``                                      ``action_units`` (a = ±1)
==============  ====================================================  ===================================
``absolute``    torque_fl, torque_fr, torque_rl, torque_rr            ± T_lim,i (the wheel's limit)
``residual``    delta_torque_fl, delta_torque_fr, delta_torque_rl,    ± r T_lim,i (r ``residual_range``)
                delta_torque_rr
``nullspace``   nullspace_axle, nullspace_diagonal                    ± r T_peak (r ``nullspace_range``)
``axle_split``  rear_share_fx, rear_share_mz                          rear share (a + 1)/2 in 0 .. 1
``pattern``     pattern, rear_share_fx, rear_share_mz                 pattern by fifths of [−1, 1]; shares
==============  ====================================================  ===================================

## Safety layer

``safety_layer="asr"`` (default ``"none"``) applies the reference's anti-slip stage (Eq. 55-60,
:mod:`hubev_gym.control.anti_slip`) after the action's torques in any mode, so an agent that only
chooses the distribution cannot spin the car; ``info["safety_layer_acted"]`` per step, the episode
metric ``safety_layer_active_fraction`` (steps on which it reduced any wheel's torque / steps).

Out-of-range actions, however large (1e308), are clipped to [−1, 1] and flagged
(``info["action_clipped"]``); NaN or inf actions, and actions that are not real numbers (complex,
strings, objects, booleans), raise ``ValueError`` with the env's state untouched.

## Observation space

Box(−10, 10, (43,), float32) (51 where a motor can fail: the motor-fault ids and a randomisation
that draws faults add the announced torque bounds per wheel, docs/design.md §14): 11 vehicle
quantities and 8 per wheel, each divided by a fixed scale
(:mod:`hubev_gym.envs.observations`; names in ``env.unwrapped.observation_names``, scales in
``observation_scales``): v_x, β, γ, β̇, γ_d, γ − γ_d, lateral and heading error, δ_f, F_x demand,
ΔM_z; per wheel ω, measured slip (Eq. 55-56), F_z, μ̂ R F_z, torque limit, g_i (Eq. 9), previous
torque command, idle loss (what a zero command costs at the wheel's speed under the idle-loss
model). The same quantities unnormalised, named and typed are ``info["context"]``
(:class:`~hubev_gym.context.AllocationContext`), for model-based policies.

## Reward

``alive − Σ penalties`` per step (motor loss power, idle drag of switched-off motors included,
yaw-rate error, sideslip, slip above a threshold, allocation residual |B_d u − v_d|), minus a
termination penalty on failure; weights and references in ``reward``
(:mod:`hubev_gym.envs.reward`). ``reward={"loss_baseline": "even_split"}`` charges instead the
loss relative to the even split of the same demand at the same state,
−w_loss (P_loss(T) − P_loss(T_even)) / P_ref from the map at the step's start ω (a learnable,
near zero-mean energy signal; ``info["counterfactual_loss_w"]`` is P_loss(T_even)). ``info["cost"]`` and
``info["costs"]`` (yaw-rate, sideslip and slip bounds) follow Safety-Gymnasium.

## Starting state

Free rolling on the path start at the scenario's initial speed (plus ``initial_speed_noise_kmh``
× a standard normal draw from the env's ``np_random``); MPC, driver, μ̂ filter and motor lags
reset. With ``randomize`` (``True`` or a mapping of ranges; on by default in ``HubEV-Random-v0``)
every reset first draws a new scenario — μ, μ̂ error, lane-change offset and side, speeds, mass —
from :mod:`hubev_gym.envs.randomization` (the draw is ``info["scenario_draw"]``; the drawn values
replace ``mu``, ``mu_hat_scale``, ``speed_kmh``, ``target_speed_kmh`` and ``mass_kg``). With
neither, the seed changes nothing: every reset gives the same episode (:attr:`HubEVEnv.deterministic`,
true for every registered id but ``HubEV-Random-v0``; a policy's leaderboard row has no interval
there).

## Motor idle-loss model

What a motor commanded below 1 N·m costs (``idle_loss``; :mod:`hubev_gym.plant.motor`): the paper's
ids ``HubEV-DLC-HighMu-v0`` and ``HubEV-DLC-LowMu-v0`` and their motor-fault twins
(``HubEV-Fault-*``) run ``ideal-off`` (the paper's reading of
Eq. 7, an idealisation: an off motor costs nothing), every other id ``pm`` (the vehicle's
permanent-magnet hub motor: an off motor drags with its iron, friction and windage losses, and
cannot be off above its back-EMF limit speed, 72 km/h). ``idle_loss="induction"`` or
``"spinning"`` select the others.

## Motor faults

On the ``HubEV-Fault-*`` ids (scenario family ``motor_fault``, docs/design.md §14) one motor fails
during the maneuver (scenario section ``fault``: ``mode`` open / stuck / derated, ``wheel``,
``time_s``, ``derate_factor``, ``detection_delay_s``; ``scenario_overrides={"fault": {...}}``);
``info["context"]`` announces it through ``torque_min_nm`` / ``torque_max_nm`` at once or, on
the ``-Delayed`` ids (option ``fault_detection_delay_s``), 0.15 s later, and the observation
carries the same bounds (entries 43-50). The episode's metrics (:meth:`HubEVEnv.episode_metrics`)
add the ``fault_*`` criteria (:mod:`hubev_gym.families.motor_fault`).

## Episode end

Terminated: ``spin_out`` (|β| > ``simulation.sideslip_limit_deg`` or heading error >
``heading_error_limit_deg``), ``off_road`` (CG beyond ``path.road_half_width_m``) and, with
``end_on_boundary`` (default), ``boundary`` (body outside the lane or a cone gate). Truncated:
``completed`` (end of the maneuver: the path's end, or for the sine with dwell of
``HubEV-ESC-SineWithDwell-v0`` a fixed time after the completion of steer) and ``time_limit``.
Every step's ``info["termination_reason"]`` says which (``"running"`` before the end;
``info["termination_code"]`` the same as an int, :data:`hubev_gym.status.TERMINATION_CODES`).

## Info

One set of keys on reset and on every step (Gymnasium's recommendation, so that replay buffers
and vector wrappers can stack them); which keys depends only on the options, never on the step,
and every value is a number, a NumPy array, a str or a dict of them, except ``context``
(:mod:`hubev_gym.envs.step_info` has the table with the batched forms):

=========================  ==========================================================================
key                        value
=========================  ==========================================================================
``context``                :class:`~hubev_gym.context.AllocationContext` of the new state
``termination_reason``     str: ``running``, ``completed``, ``time_limit``, ``spin_out``, ``off_road``,
                           ``boundary``
``termination_code``       int, the same (index in :data:`~hubev_gym.status.TERMINATION_CODES`)
``action_clipped``         bool: the action was outside [−1, 1] and clipped
``torque_cmd_nm``          float64 (4,): the torques sent to the plant [N·m], fl, fr, rl, rr
``loss_power_w``           float: the motors' loss power over the step [W]
``reward_terms``           {term: float}: the reward's penalties (:mod:`hubev_gym.envs.reward`)
``cost``, ``costs``        float, {constraint: float}: Safety-Gymnasium costs
``allocation_residual``    float64 (2,): B_d u − v_d of the commands [N, N·m] (Eq. 37)
``scenario_draw``          {quantity: value}: the episode's draw (only with ``randomize``)
``counterfactual_loss_w``  float: P_loss(T_even) [W] (only with the even-split energy signal)
``safety_layer_acted``     bool (only with a ``safety_layer``)
``demand_reachable``       bool (only in the modes that report it: ``nullspace``, ``axle_split``,
                           ``pattern``)
=========================  ==========================================================================

A reset's values of the step keys are those of a step that did nothing (zeros, False). The
**episode summary** is not in the info: it is :meth:`HubEVEnv.episode_metrics`
(``env.unwrapped.episode_metrics()``: :mod:`hubev_gym.metrics` plus the scenario family's
criteria, e.g. ``esc_*``, :mod:`hubev_gym.criteria`), the ended episode's until the next reset.
``numeric_info=True`` makes the info flat and numeric (nested keys ``context/slip_ratio``,
``reward_terms/loss``; no ``termination_reason``) for TorchRL and tensor replay buffers.
Gymnasium-style wrappers see the same keys on every step: ``DictInfoToList`` on the vector env
gives each copy this info.

## Making an env

``import hubev_gym`` registers the ids; without that import, name the module in the id and
``gym.make`` imports it: ``gym.make("hubev_gym:HubEV-DLC-LowMu-v0")`` (also the form for
tools that take an id string: rl-zoo3's ``--env``, TorchRL's ``GymEnv``). A keyword that is not
an option raises the ``TypeError`` Python gives for an unknown keyword (``HubEVEnv() got an
unexpected keyword argument 'frameskip' (...)``, with close matches), which is also a
:class:`~hubev_gym.config.errors.ConfigError`; a bad value of a known option is a ``ConfigError``.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np

from hubev_gym.actions import ActionMode, ActionType, ModeInputs, action_mode, checked_actions
from hubev_gym.config import (
    MAX_SPEED_KMH,
    ConfigError,
    ScenarioParams,
    Setup,
    SpeedProfileParams,
    check_overrides,
    check_value,
    load_scenario,
    merge,
    short,
)
from hubev_gym.context import AllocationContext
from hubev_gym.control.anti_slip import AntiSlipConstants, AntiSlipState
from hubev_gym.control.phase_region import phase_region
from hubev_gym.envs.batch_actions import SAFETY_FAULT, stage_entry
from hubev_gym.envs.batch_outputs import OutputStage
from hubev_gym.envs.observations import OBS_CLIP, ObservationBuilder
from hubev_gym.envs.options import EnvOptions
from hubev_gym.envs.randomization import Randomization
from hubev_gym.envs.reward import Reward
from hubev_gym.envs.safety import SafetyLayer
from hubev_gym.envs.step_info import F_CLIPPED, F_REACHABLE, F_SAFETY_ACTED, StepArrays, StepInfo, step_arrays
from hubev_gym.maneuvers.cycle import CycleTrace
from hubev_gym.maneuvers.speed import SpeedProfile
from hubev_gym.plant.motor import MotorModel
from hubev_gym.policy import AllocationPolicy, FunctionPolicy, is_torque_policy
from hubev_gym.registry import check_registered_name, make_torque_policy
from hubev_gym.simulation import ClosedLoop, PendingStep


class _PendingEnvStep(NamedTuple):
    """An env step between :meth:`HubEVEnv.begin_step` and :meth:`HubEVEnv.finish_step`."""

    loop: PendingStep                # the closed loop's half step (commands, steer, residual)
    clipped: bool                    # the action was out of range and clipped
    torque: np.ndarray               # the torques sent to the plant [N·m] (4,)
    safety_acted: bool | None        # the safety layer reduced a torque (None: no safety layer)
    counterfactual_w: float | None   # P_loss(T_even) of the even-split energy signal [W]
    signal_w: float | None           # P_loss(T) − P_loss(T_even) [W]
    allocation_time_s: float         # the caller's policy time + the action mapping's


# the safety layer's arguments when it is off (never read)
_NO_ASR = (False, *AntiSlipState(np.zeros(4, np.bool_), np.zeros(4), np.zeros(4), np.ones(1, np.bool_)),
           *AntiSlipConstants(0.0, 0.0, 0.0, 0.0, 0.0, 1.0))


def _changed(value: Any, default: Any) -> bool:
    """``value`` is not the option's default (an array or an odd object counts as changed)."""
    try:
        return bool(value is not default and value != default)
    except (TypeError, ValueError):
        return True


class HubEVEnv(gym.Env):
    """Torque allocation for the HubEV closed loop; configuration by :meth:`default_config` keys,
    given as a ``config`` mapping and/or keyword arguments (keywords win)."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 100}

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        """Every configuration key with its default; ``None`` = the scenario file's value (the keys
        are documented on :class:`~hubev_gym.envs.options.EnvOptions`)."""
        return EnvOptions.defaults()

    def __init__(self, config: dict | None = None, render_mode: str | None = None, **kwargs: Any):
        if config is not None and not isinstance(config, dict):
            raise ConfigError(f"HubEVEnv config = {short(config)}: expected a mapping of options")
        cfg = EnvOptions.from_mapping({**(config or {}), **kwargs}).as_config()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode = {short(render_mode)}: must be one of "
                              f"{self.metadata['render_modes']}")
        self.randomization = (Randomization.from_config(cfg["randomize"])
                              if cfg["randomize"] is not False else None)
        self.config = cfg
        self.render_mode = render_mode
        self.setup: Setup = self._load_setup(cfg)
        if self.randomization is not None:
            self._check_randomization()
        self.loop = self._first_loop(cfg)
        self._check_cycle_window(cfg["cycle_window_s"])
        self.scenario_draw: dict[str, float] | None = None
        self.reward_fn = Reward(cfg["reward"], cfg["cost"])
        features = self._can_fault() if cfg["fault_features"] is None else bool(cfg["fault_features"])
        self.obs_builder = ObservationBuilder(self.setup, fault_features=features)
        self.observation_names = self.obs_builder.names
        self.observation_scales = self.obs_builder.scales
        self.observation_space = gym.spaces.Box(-OBS_CLIP, OBS_CLIP, shape=(self.obs_builder.size,),
                                                dtype=np.float32)
        self.action_mode: ActionMode = action_mode(cfg["action_mode"])
        """The action mode's record (:mod:`hubev_gym.actions.registry`)."""
        self.action_type: ActionType = self._make_action_type(cfg)
        self.reports_demand_reachable = self.action_mode.reports_demand_reachable
        """The action mode says whether the demand was reachable (``info["demand_reachable"]``)."""
        self.action_space = self.action_type.space
        self.action_names: tuple[str, ...] = self.action_mode.names
        """Each action entry's name (the mode's, :mod:`hubev_gym.actions`; module docstring table)."""
        self.action_units: tuple[str, ...] = self.action_mode.units
        """What a_j = ±1 means for each entry (a fraction of a torque limit, a share)."""
        self._motor: MotorModel | None = None  # the counterfactual energy signal's map, built once
        self.safety: SafetyLayer | None = self._make_safety_layer()
        """The ``safety_layer`` stage and its counts, or None."""
        self.output_stage = OutputStage(self.reward_fn.kernel_constants(), self.reward_fn.cost_constants(),
                                        self.obs_builder.kernel_constants())
        """The step's reward, costs and observation (:mod:`hubev_gym.envs.batch_outputs`)."""
        self.info_spec = StepInfo(self.reward_fn.counterfactual, self.safety is not None,
                                  self.reports_demand_reachable, self.randomization is not None,
                                  cfg["numeric_info"])
        """The keys of a step's info (:mod:`hubev_gym.envs.step_info`)."""
        self._arrays = step_arrays(1)  # this env's step, a batch of one
        self._stage = None  # the native entry of the safety layer and energy signal (built on first use)
        self._stage_motor: tuple = ()  # its motor arguments
        self._stage_on = self.safety is not None or self.reward_fn.counterfactual
        self.max_episode_steps = self.loop.max_steps
        self._base_speed = self.setup.scenario.speed
        self._allocation_time_s = 0.0
        self._renderer = None
        self._time_limit_checked = False
        self.time_limit_steps: int | None = None
        """The step count of the ``TimeLimit`` the caller wrapped this env in, when it is not the
        id's registered one (:func:`hubev_gym.tools.evaluation.make_env` sets it)."""

    # --------------------------------------------------------------------------- set-up
    @staticmethod
    def _load_setup(cfg: dict, draw: str | None = None) -> Setup:
        """The setup of options ``cfg``. A bad value is reported as the option the user gave
        (``HubEVEnv option scenario_overrides.simulation.plant_dt_s = ...``; a check between fields
        names the options that changed the file), or as ``draw`` (the randomisation) when the
        overrides come from a draw; an error of the scenario file itself names the file."""
        sc = copy.deepcopy(cfg["scenario_overrides"])
        veh = copy.deepcopy(cfg["vehicle_overrides"])
        if draw is None and sc:  # the user's own values, before options replace any of them
            check_overrides(ScenarioParams, sc, "HubEVEnv option scenario_overrides")
        if cfg["mu"] is not None:
            sc = merge(sc, {"road": {"kind": "uniform", "mu": cfg["mu"]}})
        if cfg["mu_hat_scale"] is not None:
            sc = merge(sc, {"road": {"estimate_scale": cfg["mu_hat_scale"]}})
        if cfg["mass_kg"] is not None:
            veh = merge(veh, {"chassis": {"mass_kg": cfg["mass_kg"]}})
        if cfg["idle_loss"] is not None:
            sc = merge(sc, {"motor_idle_loss": cfg["idle_loss"]})
        if cfg["fault_detection_delay_s"] is not None:
            sc = merge(sc, {"fault": {"detection_delay_s": cfg["fault_detection_delay_s"]}})
        base = load_scenario(cfg["scenario"]).scenario.speed
        speed: dict = {}
        if cfg["speed_kmh"] is not None:
            speed["initial_kmh"] = cfg["speed_kmh"]
            speed["target_kmh"] = cfg["speed_kmh"] + (base.target_kmh - base.initial_kmh)
            if cfg["target_speed_kmh"] is None:  # the ramp's end must stay a valid speed
                meta = SpeedProfileParams.__dataclass_fields__["target_kmh"].metadata
                check_value(float, speed["target_kmh"], f"HubEVEnv option speed_kmh = "
                            f"{cfg['speed_kmh']} (the scenario's ramp of "
                            f"{base.target_kmh - base.initial_kmh:+g} km/h): target_kmh", **meta)
        if cfg["target_speed_kmh"] is not None:
            speed["target_kmh"] = cfg["target_speed_kmh"]
        if speed:
            sc = merge(sc, {"speed": speed})
        given = [name for name in ("mu", "mu_hat_scale", "speed_kmh", "target_speed_kmh", "idle_loss",
                                   "fault_detection_delay_s") if cfg[name] is not None]
        labels = {}
        for kind, keys in (("scenario", given), ("vehicle", ["mass_kg"] if cfg["mass_kg"] is not None
                                                 else []), ("controller", [])):
            option = f"{kind}_overrides"
            who = ([option] if cfg[option] else []) + keys
            where = draw or f"HubEVEnv option {option}"
            labels[kind] = (where, draw or f"HubEVEnv option{'s' if len(who) > 1 else ''} "
                            f"{', '.join(who) or option}")
        return load_scenario(cfg["scenario"], sc or None, veh or None, cfg["controller_overrides"] or None,
                             labels=labels)

    def _check_randomization(self) -> None:
        """Refuse, at make time, a randomisation whose draws cannot make a scenario: the
        template must be a double lane change (the draw sets its offset), and one draw (from a
        private generator: the env's own stream is untouched) must load."""
        path = self.setup.scenario.path
        if path.kind != "dlc":
            raise ConfigError(f"HubEVEnv option randomize = {short(self.config['randomize'])}: scenario "
                              f"{short(self.config['scenario'])} has a {path.kind!r} path; the draw needs "
                              "a double lane change (kind 'dlc': it sets the lane-change offset)")
        self._setup_for_draw(self.randomization.draw(np.random.default_rng(0), path.change_length_m))

    def _setup_for_draw(self, draw: dict) -> Setup:
        scenario, vehicle = Randomization.overrides(draw)
        cfg = dict(self.config, mu=None, mu_hat_scale=None, speed_kmh=None, target_speed_kmh=None,
                   mass_kg=None, scenario_overrides=merge(self.config["scenario_overrides"], scenario),
                   vehicle_overrides=merge(self.config["vehicle_overrides"], vehicle))
        rounded = {k: round(v, 4) if isinstance(v, float) else v for k, v in draw.items()}
        return self._load_setup(cfg, draw=f"HubEVEnv option randomize (the draw {short(rounded)} with "
                                     "scenario_overrides, vehicle_overrides)")

    def _can_fault(self) -> bool:
        """Whether a motor of this env can fail: the scenario family's record says so
        (:attr:`hubev_gym.criteria.Family.motor_faults`: ``motor_fault``) or the randomisation
        draws faults. Only then does the observation carry the announced torque bounds
        (docs/design.md §14), so every other id keeps its 43 entries (the option
        ``fault_features`` overrides: ``False`` runs a 43-entry agent on a fault id, blind to the
        announcement)."""
        from hubev_gym.criteria import family

        r = self.randomization
        return family(self.setup.scenario.family).motor_faults or (r is not None and r.fault.probability > 0)

    def _first_loop(self, cfg: dict) -> ClosedLoop:
        """The closed loop of a new env; a ConfigError raised while it is built (e.g. the sine
        with dwell's calibration on a vehicle that cannot reach 0.5 g) also names the options the
        user changed, which made the setup."""
        try:
            return self._make_loop()
        except ConfigError as exc:
            defaults = self.default_config()
            given = [k for k, v in cfg.items() if k != "scenario" and _changed(v, defaults[k])]
            if not given:
                raise
            raise ConfigError(f"{exc} (with the HubEVEnv options {', '.join(given)} = "
                              f"{short({k: cfg[k] for k in given})})") from None

    def _check_cycle_window(self, window_s: float) -> None:
        """``cycle_window_s`` needs a drive cycle at least that long."""
        if window_s == 0.0:
            return
        cycle = self.loop.cycle
        if cycle is None:
            raise ConfigError(f"HubEVEnv option cycle_window_s = {window_s}: scenario "
                              f"{self.setup.scenario.name!r} follows no drive cycle")
        if window_s > cycle.duration_s:
            raise ConfigError(f"HubEVEnv option cycle_window_s = {window_s}: longer than the cycle "
                              f"{cycle.name!r} ({cycle.duration_s:g} s)")

    def _draw_cycle_window(self) -> None:
        """A window of ``cycle_window_s`` from a start drawn uniformly over the cycle (np_random)."""
        window = self.config["cycle_window_s"]
        cycle = self.loop.cycle
        start = float(self.np_random.uniform(0.0, cycle.duration_s - window))
        self.loop.set_speed_profile(CycleTrace(cycle, start, window))

    def _make_loop(self) -> ClosedLoop:
        cfg = self.config
        return ClosedLoop(self.setup, upper_layer=cfg["upper_layer"], record=cfg["record_history"],
                          end_on_boundary=cfg["end_on_boundary"])

    def _redraw_scenario(self) -> None:
        """A new scenario from the randomisation ranges (observation scales and the action
        mapping stay those of the template: they do not depend on the drawn quantities)."""
        draw = self.randomization.draw(self.np_random, self.setup.scenario.path.change_length_m)
        self.setup = self._setup_for_draw(draw)
        self.loop = self._make_loop()
        self._base_speed = self.setup.scenario.speed
        self.scenario_draw = draw
        self._stage = None  # the energy signal reads the present setup's motor
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def _make_safety_layer(self) -> SafetyLayer | None:
        """The ``safety_layer`` stage: the reference's anti-slip (Eq. 55-60, the scenario's
        ``controller.anti_slip`` gains) after the action's torques, or None."""
        if self.config["safety_layer"] == "none":
            return None
        return SafetyLayer(self.setup.controller.anti_slip, self.setup.scenario.simulation.control_dt_s)

    def motor_model(self) -> MotorModel:
        """The motor's loss map and idle model (:class:`~hubev_gym.plant.motor.MotorModel`, built
        once), as the counterfactual energy signal reads them."""
        motor = self.setup.vehicle.motor
        if self._motor is None or self._motor.params != motor:
            self._motor = MotorModel(motor)
        return self._motor

    def _make_action_type(self, cfg: dict) -> ActionType:
        self._check_base(cfg["residual_base"])  # in every mode: an unused option is no excuse for nonsense
        return self.action_mode.make(ModeInputs(self.setup, cfg, self._resolve_base))

    @staticmethod
    def _check_base(base: Any) -> None:
        """What :meth:`_resolve_base` accepts, without building it."""
        if isinstance(base, str):
            check_registered_name(base, "residual_base")
        elif not (is_torque_policy(base) or callable(base)):
            raise ConfigError(f"HubEVEnv option residual_base = {short(base)}: a registered policy name, "
                              "a torque policy (allocate(context)) or a callable(context) -> torques")

    def _resolve_base(self, base: Any) -> AllocationPolicy:
        """The residual base: a registered torque policy by name (built from this env's setup), a
        torque policy object, or a ``callable(context) -> torques``; refused here, not at a step."""
        if isinstance(base, str):  # a registered name only: never a module path or a model file
            return make_torque_policy(check_registered_name(base, "residual_base"), self.setup,
                                      role="residual_base")
        self._check_base(base)
        return base if is_torque_policy(base) else FunctionPolicy(self.setup, base)

    # ---------------------------------------------------------------------------- API
    @property
    def context(self) -> AllocationContext:
        """The current allocation context (what ``info["context"]`` holds)."""
        return self.loop.context

    @property
    def record_history(self) -> bool:
        """Whether the closed loop keeps the time history (option ``record_history``)."""
        return self.loop.record

    @property
    def history(self) -> dict[str, np.ndarray]:
        """The episode's time history (:attr:`~hubev_gym.simulation.ClosedLoop.history`)."""
        return self.loop.history

    def episode_metrics(self) -> dict:
        """The episode's metrics so far (:mod:`hubev_gym.metrics`); with a ``safety_layer`` also
        ``safety_layer_active_fraction``: control steps on which it reduced any wheel's torque,
        over the steps taken."""
        out = self.loop.episode_metrics()
        if self.safety is not None:
            out["safety_layer_active_fraction"] = self.safety.active_fraction
        return out

    @property
    def deterministic(self) -> bool:
        """Whether every reset gives the same episode whatever the seed (for a deterministic
        policy): the reset draws nothing from ``np_random`` (no ``randomize``, no
        ``initial_speed_noise_kmh``), which is where the seed enters an episode."""
        return (self.randomization is None and self.config["initial_speed_noise_kmh"] == 0
                and self.config["cycle_window_s"] == 0)

    @property
    def path(self) -> Any:
        """The scenario's reference path (:class:`~hubev_gym.maneuvers.path.Path`)."""
        return self.loop.path

    @property
    def upper_layer(self) -> str:
        """``"mpc"`` or ``"none"`` (where ΔM_z comes from)."""
        return self.loop.upper_layer

    def action_for(self, torque_nm: np.ndarray, ctx: AllocationContext | None = None) -> np.ndarray:
        """The action of this env's action space whose torques are closest to ``torque_nm`` [N·m]
        in ``ctx`` (default: the current context)."""
        return self.action_type.action_for(torque_nm, self.loop.context if ctx is None else ctx)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if self.randomization is not None:
            self._redraw_scenario()
        noise = self.config["initial_speed_noise_kmh"]
        if self.config["cycle_window_s"] > 0.0:
            self._draw_cycle_window()
        elif noise > 0 and self.loop.cycle is None:  # the same ramp, shifted by a normal draw
            dv = float(self.np_random.normal()) * noise
            sp = self._base_speed
            lo, hi = 1.0, MAX_SPEED_KMH  # the shifted ramp stays a valid speed profile
            profile = SpeedProfile(dataclasses.replace(
                sp, initial_kmh=min(max(sp.initial_kmh + dv, lo), hi),
                target_kmh=min(max(sp.target_kmh + dv, lo), hi)))
            self.loop.set_speed_profile(profile)
        self._warn_short_time_limit()
        ctx = self.loop.reset()
        self.action_type.reset()
        if self.safety is not None:
            self.safety.reset()
        self._allocation_time_s = 0.0
        if self._renderer is not None:
            self._renderer.reset()
        return self.obs_builder(ctx), self.info_spec.reset_info(ctx, self.loop.termination_reason,
                                                                 self.scenario_draw)

    def _warn_short_time_limit(self) -> None:
        """Warn once when the id's registered ``TimeLimit`` (steps at the scenario file's control
        step) ends episodes before this env's own time limit (a ``control_dt_s`` override): the
        end of a time-based test (the ESC run's COS + 2.5 s) would be cut off."""
        spec = self.spec
        if self._time_limit_checked or spec is None or spec.id not in gym.registry:
            return
        self._time_limit_checked = True
        registered = self.time_limit_steps or gym.spec(spec.id).max_episode_steps
        if registered is not None and registered < self.max_episode_steps:
            import warnings

            warnings.warn(
                f"{spec.id}: the id's TimeLimit of {registered} steps ends an episode at "
                f"{registered * self.loop.dt:.3f} s with control_dt_s = {self.loop.dt:g} s, before the "
                f"scenario's max_duration_s ({self.max_episode_steps} steps): pass "
                f"gym.make(..., max_episode_steps={self.max_episode_steps}) (the tools of "
                "hubev_gym.tools.evaluation do)", stacklevel=3)

    def set_allocation_time(self, seconds: float) -> None:
        """Wall time the caller's policy took for the coming step (counted in the
        ``controller_ms_per_step`` metric with the upper layer's)."""
        self._allocation_time_s = float(seconds)

    @property
    def allocation_time_s(self) -> float:
        """The caller's policy time for the coming step [s] (:meth:`set_allocation_time`; 0 after
        a step)."""
        return self._allocation_time_s

    def step(self, action):
        pending = self.begin_step(action)
        self.loop.advance_plant(pending.loop)
        return self.finish_step(pending)

    def begin_step(self, action, clipped: bool | None = None) -> _PendingEnvStep:
        """The first half of :meth:`step`, before the plant (the action checked and mapped to
        torques, the safety layer, the counterfactual loss); the caller advances the plant
        (:meth:`~hubev_gym.simulation.ClosedLoop.advance_plant` of ``pending.loop``) and calls
        :meth:`finish_step` (:class:`~hubev_gym.envs.vector_env.HubEVVectorEnv` advances the
        plants of all its copies in one call). With ``clipped`` given, ``action`` is already
        checked and clipped (:func:`~hubev_gym.actions.checked_actions`, as the vector env
        does for its whole batch) and ``clipped`` says whether it was."""
        if clipped is None:
            a, clipped = checked_actions(action, self.action_space.shape)
        else:
            a = action
        ctx = self.loop.context
        t0 = time.perf_counter()
        torque = self.action_type.torques(a, ctx)
        acted = counterfactual_w = signal_w = None
        if self._stage_on:
            torque, acted, counterfactual_w, signal_w = self._safety_and_signal(torque, ctx)
        map_s = time.perf_counter() - t0
        return _PendingEnvStep(self.loop.begin_step(torque), clipped, torque, acted, counterfactual_w,
                               signal_w, self._allocation_time_s + map_s)

    def _safety_and_signal(self, torque: np.ndarray, ctx: AllocationContext
                           ) -> tuple[np.ndarray, bool | None, float | None, float | None]:
        """:func:`~hubev_gym.envs.batch_actions.safety_and_signal` of this env's step: (torques,
        the layer acted or None, P_loss(T_even) or None, the energy signal or None)."""
        if self._stage is None:  # the present setup's motor map
            m = self.motor_model()
            self._stage = stage_entry(m)
            self._stage_motor = (self.reward_fn.counterfactual, m.params.off_torque_threshold_nm,
                                 m.idle_model, m.grid)
        safety = self.safety
        asr = _NO_ASR if safety is None else safety.kernel_args()
        t = np.ascontiguousarray(torque, dtype=float)
        u, acted, base, signal, error = self._stage(t, self.loop.context_rows, ctx.effectiveness,
                                                    ctx.fx_demand_n, ctx.yaw_moment_demand_nm, *asr,
                                                    *self._stage_motor)
        if error == SAFETY_FAULT:
            raise ValueError(f"anti-slip: non-finite input, slip {ctx.slip_ratio.tolist()}, "
                             f"torque {t.tolist()}")
        if safety is None:
            acted = None
        else:
            safety.count(acted)
        if not self._stage_motor[0]:
            base = signal = None
        return u, acted, base, signal

    def record_step(self, arrays: StepArrays, k: int, pending: _PendingEnvStep) -> None:
        """Row ``k`` of ``arrays`` takes what :meth:`begin_step` decided (``pending``): the clip
        flag, torques, residual, the counterfactual loss, the safety layer's flag and whether the
        demand was reachable (a flag the options do not report keeps its row's value)."""
        arrays.torque_nm[k] = pending.torque
        lp = pending.loop
        arrays.residual[k] = lp.residual_fx_n, lp.residual_mz_nm
        if pending.counterfactual_w is not None:
            arrays.counterfactual_w[k] = pending.counterfactual_w
        flags = arrays.flags[k]
        flags[F_CLIPPED] = pending.clipped
        if pending.safety_acted is not None:
            flags[F_SAFETY_ACTED] = pending.safety_acted
        if self.reports_demand_reachable:
            flags[F_REACHABLE] = self.action_type.last_feasible

    def finish_step(self, pending: _PendingEnvStep):
        """The second half of :meth:`step`, after the plant advanced (:meth:`begin_step`):
        ``(observation, reward, terminated, truncated, info)``."""
        out = self.loop.finish_step(pending.loop, allocation_time_s=pending.allocation_time_s)
        self._allocation_time_s = 0.0
        arrays = self._arrays
        self.record_step(arrays, 0, pending)
        signal = pending.signal_w
        obs, reward = self.output_stage(arrays, 0, out.context, self.loop.context_rows, out.loss_power_w,
                                        out.slip_ratio, 0.0 if signal is None else signal, signal is not None,
                                        out.terminated)
        info = self.step_info(arrays, 0)
        if self.render_mode == "human":
            self.render()
        return obs, reward, out.terminated, out.truncated, info

    def step_info(self, arrays: StepArrays, k: int = 0) -> dict:
        """The info of a step that ended in the loop's present context (module docstring), read
        from row ``k`` of the step's ``arrays`` (:class:`~hubev_gym.envs.step_info.StepInfo`)
        and the loop's termination reason."""
        return self.info_spec.copy(arrays, k, self.loop.context, self.loop.termination_reason,
                                   self.scenario_draw)

    # ------------------------------------------------------------------------- render
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode (use 'rgb_array' or 'human')")
            return None
        if self._renderer is None:
            from hubev_gym.envs.rendering import TopViewRenderer

            region = phase_region(self.setup.controller.phase_plane, self.setup.scenario.road.mu)
            self._renderer = TopViewRenderer(self.loop, phase_region=(region.slope_per_s,
                                                                      region.half_width_radps))
        frame = self._renderer.render()
        if self.render_mode == "human":
            self._renderer.show(frame)
            return None
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------------- pickle
    def __getstate__(self) -> dict:
        """Pickled as its configuration: an unpickled env is the same env, freshly constructed
        (call ``reset``); compiled kernels and solver workspaces are rebuilt, not copied."""
        return {"config": self.config, "render_mode": self.render_mode}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["config"], render_mode=state["render_mode"])
