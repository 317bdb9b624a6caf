"""Gymnasium environments of HubEV-Gym, registered on ``import hubev_gym`` from the env-spec table
(:mod:`hubev_gym.envs.specs`, :data:`~hubev_gym.envs.specs.ENV_SPECS`; this table is its
:func:`~hubev_gym.envs.specs.rst_table`).

=====================================  ==============================================  =============  ======
id                                     scenario                                        idle model     steps
=====================================  ==============================================  =============  ======
``HubEV-DLC-HighMu-v0``                paper scenario 1: double lane change, μ 0.8,    ``ideal-off``  1200
                                       100 km/h
``HubEV-DLC-LowMu-v0``                 paper scenario 2: double lane change, μ 0.2,    ``ideal-off``  2500
                                       accelerating 40 → 60 km/h
``HubEV-ISO3888-Dry-v0``               ISO 3888-1 cone gates, μ 1.0, 60 km/h           ``pm``         1400
``HubEV-DLC-MuDrop-v0``                μ 0.8 → 0.25 at X = 45 m, the μ estimate 0.5 s  ``pm``         2000
                                       late, 60 → 70 km/h
``HubEV-SplitMu-Launch-v0``            split-μ launch: full pedal 15 → 60 km/h, left   ``pm``         2500
                                       wheels on μ 0.2, right on 0.8
``HubEV-SplitMu-Launch-Mirrored-v0``   the split-μ launch with the sides swapped:      ``pm``         2500
                                       left μ 0.8, right 0.2
``HubEV-Random-v0``                    the training distribution: a double lane        ``pm``         3500
                                       change with μ, μ-estimate error, offset,
                                       speeds and mass drawn per episode
``HubEV-ESC-SineWithDwell-v0``         the ESC sine with dwell (FMVSS 126 / UN R140):  ``pm``         550
                                       μ 1.0, 80 km/h coasting, 0.7 Hz, 500 ms dwell
``HubEV-Fault-HighMu-v0``              scenario 1 with the rear-left motor failing     ``ideal-off``  1200
                                       (open) at 2.5 s, announced at once
``HubEV-Fault-LowMu-v0``               scenario 2 with the rear-left motor failing     ``ideal-off``  2500
                                       (open) at 5.5 s, announced at once
``HubEV-Fault-HighMu-Delayed-v0``      scenario 1's motor fault, announced 0.15 s      ``ideal-off``  1200
                                       after it
``HubEV-Fault-LowMu-Delayed-v0``       scenario 2's motor fault, announced 0.15 s      ``ideal-off``  2500
                                       after it
``HubEV-Fault-Accel-Open-v0``          rear-right motor at 3.8 s, 85 km/h under 0.46   ``pm``         1200
                                       g, μ 1.0: inverter off; announced 0.15 s
                                       later, driver holds 1 s
``HubEV-Fault-Accel-ShortCircuit-v0``  rear-right motor at 3.8 s, 85 km/h under 0.46   ``pm``         1200
                                       g, μ 1.0: three-phase winding short circuit
                                       (braking T_sc(ω)); announced 0.15 s later,
                                       driver holds 1 s
``HubEV-Fault-Accel-Generating-v0``    rear-right motor at 3.8 s, 85 km/h under 0.46   ``pm``         1200
                                       g, μ 1.0: inverter off, diodes rectifying
                                       above the back-EMF speed; announced 0.15 s
                                       later, driver holds 1 s
``HubEV-Fault-Accel-Runaway-v0``       rear-right motor at 3.8 s, 85 km/h under 0.46   ``pm``         1200
                                       g, μ 1.0: torque driven to +T_lim; announced
                                       0.15 s later, driver holds 1 s
``HubEV-Fault-Accel-Reversed-v0``      rear-right motor at 3.8 s, 85 km/h under 0.46   ``pm``         1200
                                       g, μ 1.0: torque command's sign flipped;
                                       announced 0.15 s later, driver holds 1 s
``HubEV-Fault-Accel-Seized-v0``        rear-right motor at 3.8 s, 85 km/h under 0.46   ``pm``         1200
                                       g, μ 1.0: wheel locked (ω = 0, the tire
                                       slides); announced 0.15 s later, driver holds
                                       1 s
``HubEV-DLC-NearLimit-085-v0``         scenario 1's path at 100 km/h on μ 0.4848: a    ``pm``         1200
                                       peak path demand of 0.85 μ g
``HubEV-DLC-NearLimit-100-v0``         scenario 1's path at 100 km/h on μ 0.4121: a    ``pm``         1200
                                       peak path demand of 1.00 μ g
``HubEV-DLC-NearLimit-110-v0``         scenario 1's path at 100 km/h on μ 0.3747: a    ``pm``         1200
                                       peak path demand of 1.10 μ g
``HubEV-DLC-NearLimit-120-v0``         scenario 1's path at 100 km/h on μ 0.3434: a    ``pm``         1200
                                       peak path demand of 1.20 μ g
``HubEV-DLC-NearLimit-130-v0``         scenario 1's path at 100 km/h on μ 0.3170: a    ``pm``         1200
                                       peak path demand of 1.30 μ g
``HubEV-DLC-NearLimit-140-v0``         scenario 1's path at 100 km/h on μ 0.2944: a    ``pm``         1200
                                       peak path demand of 1.40 μ g
``HubEV-Cycle-WLTC-v0``                WLTC class 3b (1800 s, 23.27 km) on a straight  ``pm``         180500
                                       dry road: blended brakes, resistive pack
``HubEV-Cycle-UDDS-v0``                US EPA UDDS (1369 s, 11.99 km) on a straight    ``pm``         137400
                                       dry road: blended brakes, resistive pack
``HubEV-Cycle-HWFET-v0``               US EPA HWFET (765 s, 16.51 km) on a straight    ``pm``         77000
                                       dry road: blended brakes, resistive pack
``HubEV-Cycle-US06-v0``                US EPA US06 (600 s, 12.89 km) on a straight     ``pm``         60500
                                       dry road: blended brakes, resistive pack
=====================================  ==============================================  =============  ======

The scenario families (:mod:`hubev_gym.families`): ``near_limit`` (the μ sweep,
:mod:`hubev_gym.families.near_limit`), ``sine_with_dwell`` (amplitude and direction by
``scenario_overrides={"steering": {...}}``; ``esc_*`` metrics, :mod:`hubev_gym.families.esc`),
``split_mu_launch`` (:mod:`hubev_gym.families.split_mu`), ``motor_fault``; the ``-Delayed`` fault
ids announce the fault :data:`FAULT_DETECTION_DELAY_S` after it.

The motor-fault ids (docs/design.md §14) take other modes, wheels and times through
``scenario_overrides={"fault": {"mode": "stuck", "wheel": "fl", "time_s": 3.0}}`` (modes
``open``, ``stuck``, ``derated`` with ``derate_factor``, ``short_circuit``, ``generating``,
``runaway``, ``reversed``, ``seized``; ``driver_reaction_s``: the driver's hold); their observation
has 51 entries (the announced torque bounds per wheel, :mod:`hubev_gym.envs.observations`), every
other id keeps 43. The ``HubEV-Fault-Accel-*`` ids (scenario ``fault_straight_accel``) fail the
rear-right motor at peak torque, at speed under hard acceleration, with the driver holding the
handwheel for :data:`~hubev_gym.config.DRIVER_REACTION_S`; their graded score against the healthy
twin is :func:`hubev_gym.families.motor_fault.evaluate_with_healthy_twin` (``hubev-eval
--healthy-twin``). Scenario ``fault_dlc_accel`` is the same fault mid-corner (no id: the hold in
the lane change takes the healthy twin off its path too).

The idle model is what a switched-off motor costs (``idle_loss`` option,
:mod:`hubev_gym.plant.motor`): the paper's scenarios keep the paper's ``ideal-off`` reading of
Eq. 7 (an idealisation), every other id the vehicle's own permanent-magnet motor, ``pm``.

The test set of learned allocators is the two paper scenarios plus ``HubEV-Random-v0`` reset
with the fixed held-out seeds :data:`HELD_OUT_SEEDS`; training never resets with those seeds
(``hubev-train`` refuses a seed range that overlaps them).

Keyword arguments of ``gym.make`` are :meth:`HubEVEnv.default_config` keys. Every id's
``vector_entry_point`` is :class:`~hubev_gym.envs.vector_env.HubEVVectorEnv`:
``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` steps N copies
together, the plants in one compiled call, each copy bit for bit the single env's episode.
:class:`HubEVEnv` and :class:`HubEVVectorEnv` are imported on first use.
"""

from hubev_gym._lazy import lazy_getattr
from hubev_gym.envs.specs import (
    ENV_OPTIONS,
    ENV_SCENARIOS,
    ENV_SPECS,
    FAULT_DETECTION_DELAY_S,
    HELD_OUT_SEEDS,
    EnvIdSpec,
    env_ids,
    register_envs,
)

__all__ = ["ENV_OPTIONS", "ENV_SCENARIOS", "ENV_SPECS", "FAULT_DETECTION_DELAY_S", "HELD_OUT_SEEDS",
           "EnvIdSpec", "HubEVEnv", "HubEVVectorEnv", "env_ids", "register_envs"]
__getattr__ = lazy_getattr(__name__, {"HubEVEnv": "hubev_gym.envs.hubev_env",
                                      "HubEVVectorEnv": "hubev_gym.envs.vector_env"})
