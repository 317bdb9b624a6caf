"""The env's part of a batched step: reward terms, reward, costs and observation of N copies in one
compiled call (:func:`env_outputs_batch`), the kernels of the single env's step
(:func:`~hubev_gym.envs.reward.penalty_terms`, :func:`~hubev_gym.envs.reward.cost_indicators`,
the observation's ``_fill``) run over the copies that a :class:`~hubev_gym.loop_batch.LoopBatch`
stepped, reading the same context blocks. :class:`EnvOutputs` keeps each copy's constants.
"""

from __future__ import annotations

import numba
import numpy as np

from hubev_gym._numba import native_entry
from hubev_gym.envs.observations import OBS_CLIP, _fill, _fill_fault
from hubev_gym.envs.reward import COST_NAMES, TERM_NAMES, cost_indicators, penalty_terms
from hubev_gym.loop_batch import (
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
)

# columns of EnvOutputs.consts
E_ALIVE, E_PENALTY, E_RADIUS, E_FAULT_FEATURES = range(4)


@numba.njit(cache=True)
def env_outputs_batch(ks, scalars, rows, step_rows, residual, signal, use_signal, terminated, consts,
                      reward_k, cost_k, invs, obs, rewards, terms, costs, cost_sum, loss_w):
    """For the copies ``ks``: the loss power over the step (``loss_w``, W), the penalty terms
    (``terms`` (N, 5), on the counterfactual ``signal`` where ``use_signal``), the reward, the
    cost indicators and their sum, and the observation (``obs`` (N, n_obs) float32) of the next
    context (blocks of :meth:`LoopBatch.finish <hubev_gym.loop_batch.LoopBatch.finish>`); as
    :meth:`HubEVEnv.finish_step <hubev_gym.envs.hubev_env.HubEVEnv.finish_step>`."""
    for j in range(ks.shape[0]):
        k = ks[j]
        sc, w, c = scalars[k], rows[k], consts[k]
        p = step_rows[k][0]
        total = 0.0
        for i in range(4):
            total += p[i]
        loss_w[k] = total
        slip = step_rows[k][1]
        yaw_err = sc[C_GAMMA] - sc[C_GAMMA_D]
        beta = sc[C_BETA]
        t = penalty_terms(reward_k[k], signal[k] if use_signal[k] else total, yaw_err, beta, slip[0], slip[1],
                          slip[2], slip[3], residual[k, 0], residual[k, 1])
        s = 0.0
        for i in range(5):
            terms[k, i] = t[i]
            s += t[i]
        r = c[E_ALIVE] - s
        if terminated[k]:
            r -= c[E_PENALTY]
        rewards[k] = r
        ci = cost_indicators(cost_k[k], yaw_err, beta, slip[0], slip[1], slip[2], slip[3])
        s = 0.0
        for i in range(3):
            costs[k, i] = ci[i]
            s += ci[i]
        cost_sum[k] = s
        inv = invs[k]
        _fill(obs[k], inv, OBS_CLIP, sc[C_VX], beta, sc[C_GAMMA], sc[C_BETA_DOT], sc[C_GAMMA_D], sc[C_LAT],
              sc[C_HEADING], sc[C_DELTA], sc[C_FX], sc[C_MZ], w[0], w[1], w[2], w[3], w[4], w[7], w[6], w[8],
              c[E_RADIUS])
        if c[E_FAULT_FEATURES] != 0.0:
            _fill_fault(obs[k], inv, OBS_CLIP, w[10], w[11])


class EnvOutputs:
    """Each copy's reward weights, cost bounds and observation scales (:meth:`set` after every
    reset: a redrawn scenario has its own), and :meth:`compute` over the copies of a step."""

    def __init__(self, n: int):
        self.n = int(n)
        self.consts = np.zeros((self.n, 4))
        self._lists: tuple | None = None
        self._entry = None  # the kernel's native entry point (typed on first use)

    def set(self, k: int, env) -> None:
        """Slot ``k`` takes copy ``env``'s present reward, costs and observation builder."""
        ob, rf = env.obs_builder, env.reward_fn
        self.consts[k] = (rf.w.alive, rf.w.termination_penalty, ob._radius, 1.0 if ob.fault_features else 0.0)
        items = (rf.constants, rf.cost_bounds, ob._inv)
        if self._lists is None:
            self._lists = tuple(numba.typed.List([v] * self.n) for v in items)
        for lst, v in zip(self._lists, items, strict=True):
            lst[k] = v

    def compute(self, ks: np.ndarray, blocks: tuple, residual: np.ndarray, signal: np.ndarray,
                use_signal: np.ndarray, terminated: np.ndarray, obs: np.ndarray,
                rewards: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Fill ``obs`` and ``rewards`` at the copies ``ks`` from the context ``blocks``
        (scalars, rows, B_d, outcome rows); returns (terms (N, 5), costs (N, 3), cost sum (N,),
        loss power (N,)), rows of ``ks`` defined."""
        scalars, rows, _, step_rows = blocks
        n = self.n
        terms, costs = np.zeros((n, len(TERM_NAMES))), np.zeros((n, len(COST_NAMES)))
        cost_sum, loss_w = np.zeros(n), np.zeros(n)
        args = (ks, scalars, rows, step_rows, residual, signal, use_signal, terminated, self.consts,
                *self._lists, obs, rewards, terms, costs, cost_sum, loss_w)
        if self._entry is None:
            self._entry = native_entry(env_outputs_batch, *args)
        self._entry(*args)
        return terms, costs, cost_sum, loss_w
