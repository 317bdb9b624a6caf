"""Scenario families (``ScenarioParams.family``), one module (or package) each: it defines the
family's criteria (its ``<prefix>_*`` episode metrics) and registers the family's record
(:class:`hubev_gym.criteria.Family`) at its import. Every module here is imported on the first
family lookup (:func:`hubev_gym.criteria.families`), so a new family is a module here plus its
scenario file (and its env ids, rows of :data:`hubev_gym.envs.specs.ENV_SPECS`). This table is
:func:`hubev_gym.criteria.family_table`:

===================  ========================================  ===========
family               module                                    prefix
===================  ========================================  ===========
``drive_cycle``      :mod:`hubev_gym.families.drive_cycle`     cycle_
``motor_fault``      :mod:`hubev_gym.families.motor_fault`     fault_
``near_limit``       :mod:`hubev_gym.families.near_limit`      near_limit_
``path_following``   :mod:`hubev_gym.families.path_following`  —
``sine_with_dwell``  :mod:`hubev_gym.families.esc`             esc_
``split_mu_launch``  :mod:`hubev_gym.families.split_mu`        split_mu_
===================  ========================================  ===========
"""
