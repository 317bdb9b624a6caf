"""The env's second half step after the closed loop, written once for one vehicle and for N: the
loss power over the step, the reward terms, the reward, the cost indicators and the observation of
the next context (:func:`outputs_row`: :func:`~hubev_gym.envs.reward.penalty_terms`,
:func:`~hubev_gym.envs.reward.cost_indicators`,
:func:`~hubev_gym.envs.observations.fill_observation`). The single env runs it on its own
context (:class:`OutputStage`); :func:`env_outputs_batch` runs it over the copies a
:class:`~hubev_gym.loop_batch.LoopBatch` stepped, reading the context blocks
(:mod:`hubev_gym.context`); :class:`EnvOutputs` keeps each copy's constants, stacked.
"""

from __future__ import annotations

import numba
import numpy as np

from hubev_gym._numba import compiled_entry, native_entry
from hubev_gym.context import (
    C_BETA,
    C_BETA_DOT,
    C_DELTA,
    C_FX,
    C_GAMMA,
    C_GAMMA_D,
    C_HEADING,
    C_LAT,
    C_MZ,
    C_VX,
    N_CONTEXT_ROWS,
    O_LOSS_POWER,
    O_TRUE_SLIP,
    R_IDLE_LOSS,
    R_LIMIT,
    R_LOAD,
    R_LOSS_COEFFICIENT,
    R_MU_HAT,
    R_OMEGA,
    R_PREV_CMD,
    R_SLIP,
    R_TORQUE_MAX,
    R_TORQUE_MIN,
    AllocationContext,
)
from hubev_gym.envs.observations import OBS_CLIP, ObservationConstants, fill_fault_bounds, fill_observation
from hubev_gym.envs.reward import CostConstants, RewardConstants, cost_indicators, penalty_terms
from hubev_gym.envs.step_info import StepArrays

REWARD_RECORD = np.dtype([(f, float) for f in RewardConstants._fields])
"""One copy's :class:`RewardConstants` as a record (a batch stacks them)."""
COST_RECORD = np.dtype([(f, float) for f in CostConstants._fields])


@numba.njit(cache=True)
def outputs_row(obs, terms, costs, rk, ck, inv, radius, fault_features, vx, beta, gamma, beta_dot, gamma_d,
                lat, heading, delta, fx, mz, w, loss_power, true_slip, res_fx, res_mz, signal, use_signal,
                terminated) -> tuple[float, float, float]:
    """One vehicle's step outputs: the penalty terms into ``terms`` (on the counterfactual
    ``signal`` where ``use_signal``, else on the loss power), the cost indicators into ``costs``,
    the observation of the next context (its fields ``vx`` ... ``mz`` and its wheel block ``w``
    (N_CONTEXT_ROWS, 4)) into ``obs`` (float32); returns (reward, cost sum, loss power over the
    step [W]). ``rk``, ``ck``: the env's :class:`RewardConstants`, :class:`CostConstants` (or
    records of them); ``inv``, ``radius``, ``fault_features``: its :class:`ObservationConstants`;
    ``loss_power``, ``true_slip``: the step's outcome rows (4,)."""
    total = 0.0
    for i in range(4):
        total += loss_power[i]
    yaw_err = gamma - gamma_d
    s0, s1, s2, s3 = true_slip[0], true_slip[1], true_slip[2], true_slip[3]
    t = penalty_terms(rk, signal if use_signal else total, yaw_err, beta, s0, s1, s2, s3, res_fx, res_mz)
    s = 0.0
    for i in range(5):
        terms[i] = t[i]
        s += t[i]
    reward = rk.alive - s
    if terminated:
        reward -= rk.termination_penalty
    ci = cost_indicators(ck, yaw_err, beta, s0, s1, s2, s3)
    c = 0.0
    for i in range(3):
        costs[i] = ci[i]
        c += ci[i]
    fill_observation(obs, inv, OBS_CLIP, vx, beta, gamma, beta_dot, gamma_d, lat, heading, delta, fx, mz,
          w[R_OMEGA], w[R_SLIP], w[R_LOAD], w[R_MU_HAT], w[R_LIMIT], w[R_LOSS_COEFFICIENT], w[R_PREV_CMD],
          w[R_IDLE_LOSS], radius)
    if fault_features:
        fill_fault_bounds(obs, inv, OBS_CLIP, w[R_TORQUE_MIN], w[R_TORQUE_MAX])
    return reward, c, total


@numba.njit(cache=True)
def env_outputs_batch(ks, scalars, rows, step_rows, residual, signal, use_signal, terminated, reward_k,
                      cost_k, invs, radius, fault_features, obs, rewards, terms, costs, cost_sum, loss_w):
    """:func:`outputs_row` of the copies ``ks`` in the next contexts of the blocks of
    :meth:`LoopBatch.finish <hubev_gym.loop_batch.LoopBatch.finish>`, each copy's constants row
    k of ``reward_k``, ``cost_k`` (records), ``invs``, ``radius``, ``fault_features``: fills
    ``obs`` (N, n_obs) float32, ``rewards``, ``terms`` (N, 5), ``costs`` (N, 3), ``cost_sum``,
    ``loss_w``."""
    for j in range(ks.shape[0]):
        k = ks[j]
        sc, p = scalars[k], step_rows[k]
        rewards[k], cost_sum[k], loss_w[k] = outputs_row(
            obs[k], terms[k], costs[k], reward_k[k], cost_k[k], invs[k], radius[k], fault_features[k],
            sc[C_VX], sc[C_BETA], sc[C_GAMMA], sc[C_BETA_DOT], sc[C_GAMMA_D], sc[C_LAT], sc[C_HEADING],
            sc[C_DELTA], sc[C_FX], sc[C_MZ], rows[k], p[O_LOSS_POWER], p[O_TRUE_SLIP], residual[k, 0],
            residual[k, 1], signal[k], use_signal[k], terminated[k])


class OutputStage:
    """One env's :func:`outputs_row`: its reward and cost constants and observation layout, and
    :meth:`__call__` on a finished step."""

    def __init__(self, reward: RewardConstants, cost: CostConstants, obs: ObservationConstants):
        self.reward, self.cost, self.obs = reward, cost, obs
        ro, w = np.zeros(4), np.zeros((N_CONTEXT_ROWS, 4))
        ro.flags.writeable = w.flags.writeable = False
        n_obs = obs.inv_scales.shape[0]
        self._entry = compiled_entry(
            outputs_row, np.zeros(n_obs, np.float32), np.zeros(5), np.zeros(3), reward, cost, obs.inv_scales,
            obs.radius_m, obs.fault_features, *([0.0] * 10), w, ro, ro, 0.0, 0.0, 0.0, False, False)

    def __call__(self, arrays: StepArrays, k: int, ctx: AllocationContext, wheel_rows: np.ndarray,
                 loss_power: np.ndarray, true_slip: np.ndarray, signal: float, use_signal: bool,
                 terminated: bool) -> tuple[np.ndarray, float]:
        """Row ``k`` of ``arrays`` (loss power, terms, cost, costs; its residual read) for a step
        that ended in ``ctx`` (its wheel block ``wheel_rows``, :attr:`ClosedLoop.context_rows
        <hubev_gym.simulation.ClosedLoop.context_rows>`); returns (observation, reward)."""
        o = self.obs
        obs = np.empty(o.inv_scales.shape[0], np.float32)
        res = arrays.residual[k]
        reward, arrays.cost[k], arrays.loss_w[k] = self._entry(
            obs, arrays.terms[k], arrays.costs[k], self.reward, self.cost, o.inv_scales, o.radius_m,
            o.fault_features, ctx.speed_mps, ctx.sideslip_rad, ctx.yaw_rate_radps, ctx.sideslip_rate_radps,
            ctx.yaw_rate_ref_radps, ctx.lateral_error_m, ctx.heading_error_rad, ctx.delta_rad,
            ctx.fx_demand_n, ctx.yaw_moment_demand_nm, wheel_rows, loss_power, true_slip, res[0], res[1],
            signal, use_signal, terminated)
        return obs, reward

    def __getstate__(self) -> dict:
        return {"reward": self.reward, "cost": self.cost, "obs": self.obs}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["reward"], state["cost"], state["obs"])


class EnvOutputs:
    """Each copy's reward and cost constants and observation layout, stacked (:meth:`set` after
    every reset: a redrawn scenario has its own), and :meth:`compute` over the copies of a step."""

    def __init__(self, n: int):
        self.n = int(n)
        self.reward = np.zeros(self.n, REWARD_RECORD)
        self.cost = np.zeros(self.n, COST_RECORD)
        self.radius = np.zeros(self.n)
        self.fault_features = np.zeros(self.n, np.bool_)
        self.inv: np.ndarray | None = None  # (N, n_obs), sized by the first copy
        self._entry = None  # the kernel's native entry point (typed on first use)

    def set(self, k: int, env) -> None:
        """Slot ``k`` takes copy ``env``'s present reward, costs and observation layout."""
        stage = env.output_stage
        o = stage.obs
        if self.inv is None:
            self.inv = np.zeros((self.n, o.inv_scales.shape[0]))
        self.reward[k] = tuple(stage.reward)
        self.cost[k] = tuple(stage.cost)
        self.inv[k] = o.inv_scales
        self.radius[k] = o.radius_m
        self.fault_features[k] = o.fault_features

    def compute(self, ks: np.ndarray, blocks: tuple, residual: np.ndarray, signal: np.ndarray,
                use_signal: np.ndarray, terminated: np.ndarray, obs: np.ndarray, rewards: np.ndarray,
                arrays: StepArrays) -> None:
        """Fill ``obs``, ``rewards`` and the ``arrays`` rows (terms, costs, cost, loss power) of
        the copies ``ks`` from the context ``blocks`` (scalars, rows, B_d, outcome rows)."""
        scalars, rows, _, step_rows = blocks
        args = (ks, scalars, rows, step_rows, residual, signal, use_signal, terminated, self.reward,
                self.cost, self.inv, self.radius, self.fault_features, obs, rewards, arrays.terms,
                arrays.costs, arrays.cost, arrays.loss_w)
        if self._entry is None:
            self._entry = native_entry(env_outputs_batch, *args)
        self._entry(*args)
