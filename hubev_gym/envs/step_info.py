"""The info of an env step, built once for one vehicle and for N: the keys an env reports
(:class:`StepInfo`), read from the step's arrays (:class:`StepArrays`, leading axis N; the single
env's N is 1) either as one copy's dict of Python values (:meth:`StepInfo.copy`) or as the vector
env's batched dict (:meth:`StepInfo.batched`: what Gymnasium's vector convention makes of the
copies' dicts, keys, values, dtypes and ``_key`` masks alike).

One env reports **one set of keys on every step and on reset** (Gymnasium's recommendation: a
replay buffer or a vector wrapper stacks them): which keys depends only on the options (the last
three rows), never on the step. Reset's values of the step keys are those of a step that did
nothing (zeros, False, ``demand_reachable`` True).

=========================  ==================================  =====================================
key                        per copy                            batched (N copies)
=========================  ==================================  =====================================
``context``                :class:`AllocationContext`          :class:`ContextArray` object (N,)
``termination_reason``     str (``"running"`` until the end)    object (N,) of str
``termination_code``       int (:data:`TERMINATION_CODES`)     int64 (N,)
``action_clipped``         bool                                bool (N,)
``torque_cmd_nm``          float64 (4,) [N·m]                  float64 (N, 4)
``loss_power_w``           float [W]                           float64 (N,)
``reward_terms``           {term: float}                       {term: float64 (N,)}
``cost``, ``costs``        float, {constraint: float}          float64 (N,), {constraint: (N,)}
``allocation_residual``    float64 (2,) [N, N·m]               float64 (N, 2)
``scenario_draw``          {quantity: float} (randomize)       {quantity: float64 (N,)}
``counterfactual_loss_w``  float [W] (the energy signal on)    float64 (N,)
``safety_layer_acted``     bool (a safety layer)               bool (N,)
``demand_reachable``       bool (the mode reports it)          bool (N,)
=========================  ==================================  =====================================

With the option ``numeric_info=True`` the info is flat and every value a number or an array (what
TorchRL's ``GymWrapper`` and tensor replay buffers store): a nested dict's entries become keys
``outer/inner`` (``context/slip_ratio`` (4,), ``reward_terms/loss``, ``costs/slip``,
``scenario_draw/mu``; batched (N, ...)), and ``termination_reason`` is left out
(``termination_code`` says it); a policy that reads ``info["context"]`` as an
:class:`AllocationContext` needs the default.

The episode summary is not an info key: it is ``env.unwrapped.episode_metrics()`` (the ended
episode's until the next reset; a vector env's copies: ``envs.call("episode_metrics")`` before
they reset).
"""

from __future__ import annotations

from operator import itemgetter
from typing import Any

import numpy as np

from hubev_gym.context import AllocationContext, ContextArray, split_context
from hubev_gym.envs.reward import COST_NAMES, TERM_NAMES
from hubev_gym.status import TERMINATION_CODES, TerminationReason

_CODE = {reason: code for code, reason in enumerate(TERMINATION_CODES)}

# columns of StepArrays.values and StepArrays.flags
V_LOSS = 0
V_TERMS = slice(1, 1 + len(TERM_NAMES))
V_COST = V_TERMS.stop
V_COSTS = slice(V_COST + 1, V_COST + 1 + len(COST_NAMES))
V_RESIDUAL = slice(V_COSTS.stop, V_COSTS.stop + 2)
V_COUNTERFACTUAL = V_RESIDUAL.stop
N_VALUES = V_COUNTERFACTUAL + 1
F_CLIPPED, F_SAFETY_ACTED, F_REACHABLE = range(3)


class StepArrays:
    """What a step's infos are read from, row k for copy k: the float ``values`` (N, N_VALUES) and
    bool ``flags`` (N, 3) blocks (one row is one conversion to Python values) and the torques; the
    other attributes are views of the blocks' columns."""

    def __init__(self, n: int):
        self.values = np.zeros((n, N_VALUES))
        self.flags = np.zeros((n, 3), np.bool_)
        self.flags[:, F_REACHABLE] = True
        self.torque_nm = np.zeros((n, 4))
        """The torques sent to the plant [N·m] (N, 4)."""
        v, f = self.values, self.flags
        self.loss_w = v[:, V_LOSS]                  # the motors' loss power over the step [W]
        self.terms = v[:, V_TERMS]                  # the reward's penalty terms (TERM_NAMES)
        self.cost = v[:, V_COST]                    # the cost indicators' sum
        self.costs = v[:, V_COSTS]                  # the cost indicators (COST_NAMES)
        self.residual = v[:, V_RESIDUAL]            # B_d u − v_d [N, N·m]
        self.counterfactual_w = v[:, V_COUNTERFACTUAL]  # P_loss(T_even) of the energy signal [W]
        self.clipped = f[:, F_CLIPPED]              # the action was out of range and clipped
        self.safety_acted = f[:, F_SAFETY_ACTED]    # the safety layer reduced a torque
        self.reachable = f[:, F_REACHABLE]          # the action mode met the demand

    @property
    def n(self) -> int:
        return self.values.shape[0]


def step_arrays(n: int) -> StepArrays:
    """Zeroed :class:`StepArrays` of ``n`` copies."""
    return StepArrays(n)


def _columns(names: tuple[str, ...], block: np.ndarray) -> dict:
    """A sub-info of float keys ``names`` (the columns of ``block`` (N, len(names))), batched."""
    return with_masks(dict(zip(names, block.T.copy(), strict=True)), block.shape[0])


_KEYS = ("action_clipped", "torque_cmd_nm", "loss_power_w", "reward_terms", "cost", "costs",
         "allocation_residual", "counterfactual_loss_w", "safety_layer_acted", "demand_reachable")
"""The info keys read from a step's arrays, in order (the module table)."""


def _copy_values(v: list, f: list, t: np.ndarray) -> tuple:
    """Every :data:`_KEYS` value of one copy, from its row's Python values ``v``, flags ``f`` and
    torques ``t``."""
    return (f[F_CLIPPED], t, v[V_LOSS], dict(zip(TERM_NAMES, v[V_TERMS], strict=True)), v[V_COST],
            dict(zip(COST_NAMES, v[V_COSTS], strict=True)), np.array(v[V_RESIDUAL]), v[V_COUNTERFACTUAL],
            f[F_SAFETY_ACTED], f[F_REACHABLE])


def _batched_values(a: StepArrays) -> tuple:
    """Every :data:`_KEYS` value of N copies, batched."""
    return (a.clipped.copy(), a.torque_nm.copy(), a.loss_w.copy(), _columns(TERM_NAMES, a.terms),
            a.cost.copy(), _columns(COST_NAMES, a.costs), a.residual.copy(), a.counterfactual_w.copy(),
            a.safety_acted.copy(), a.reachable.copy())


def _stacked(values: list) -> np.ndarray:
    """One key's values of N copies as ``SyncVectorEnv`` batches them: numbers in an array of their
    type, anything else an object array."""
    first = values[0]
    if type(first) in (int, float, bool) or isinstance(first, np.number):
        return np.array(values, dtype=type(first))
    out = np.full(len(values), None, dtype=object)
    for k, v in enumerate(values):
        out[k] = v
    return out


def with_masks(values: dict, n: int) -> dict:
    """``values`` with Gymnasium's ``_key`` mask after each key (every copy has every key)."""
    mask = np.ones((len(values), n), np.bool_)
    out: dict[str, Any] = {}
    for j, (key, v) in enumerate(values.items()):
        out[key] = v
        out[f"_{key}"] = mask[j]
    return out


class StepInfo:
    """The step info of one env's options: which keys it reports (:attr:`keys`, module table)
    and how they are read from a step's :class:`StepArrays`."""

    def __init__(self, counterfactual: bool, safety_layer: bool, demand_reachable: bool,
                 scenario_draw: bool = False, numeric: bool = False):
        optional = {"counterfactual_loss_w": counterfactual, "safety_layer_acted": safety_layer,
                    "demand_reachable": demand_reachable}
        self.array_keys = tuple(k for k in _KEYS if optional.get(k, True))
        """The keys read from the arrays, in order."""
        self.scenario_draw = scenario_draw
        """The info has ``scenario_draw`` (the options randomise the scenario)."""
        self.numeric = numeric
        """Numbers and arrays only (option ``numeric_info``): ``context`` a dict of its fields, no
        ``termination_reason``."""
        self.keys = ("context", *(() if numeric else ("termination_reason",)), "termination_code",
                     *self.array_keys, *(("scenario_draw",) if scenario_draw else ()))
        """Every key of a step's (and a reset's) info."""
        self._pick = itemgetter(*(_KEYS.index(k) for k in self.array_keys))
        self._idle = step_arrays(1)  # a step that did nothing: the reset's values

    def copy(self, arrays: StepArrays, k: int, context: AllocationContext, reason: TerminationReason,
             draw: dict | None = None) -> dict:
        """Copy ``k``'s info: Python values (fresh arrays) of row ``k``; ``draw`` the scenario draw
        (when the options randomise)."""
        values = _copy_values(arrays.values[k].tolist(), arrays.flags[k].tolist(), arrays.torque_nm[k].copy())
        head = (context._asdict(), _CODE[reason]) if self.numeric else (context, reason.value, _CODE[reason])
        info = dict(zip(self.keys, (*head, *self._pick(values)), strict=False))
        if self.scenario_draw:
            info["scenario_draw"] = dict(draw or {})
        return flat(info) if self.numeric else info

    def reset_info(self, context: AllocationContext, reason: TerminationReason, draw: dict | None) -> dict:
        """The info of a reset: the step keys with the values of a step that did nothing."""
        return self.copy(self._idle, 0, context, reason, draw)

    def batched(self, arrays: StepArrays, context: AllocationContext,
                draws: list[dict] | None = None) -> dict:
        """The vector info of a step where every copy stepped and none ended: ``context`` the
        copies' contexts (a :class:`ContextArray` of ``context``, their batch), every reason
        ``"running"``; ``draws`` each copy's scenario draw (when the options randomise)."""
        n = arrays.n
        reasons = np.full(n, None, dtype=object)
        reasons[:] = TerminationReason.RUNNING.value
        values: dict[str, Any] = {"context": ContextArray(split_context(context), context),
                                  "termination_reason": reasons,
                                  "termination_code": np.full(n, _CODE[TerminationReason.RUNNING])}
        if self.numeric:
            values["context"] = context._asdict()
            del values["termination_reason"]
        values.update(zip(self.array_keys, self._pick(_batched_values(arrays)), strict=True))
        out = with_masks(values, n)
        if self.scenario_draw:
            drawn = {name: _stacked([d[name] for d in draws]) for name in draws[0]}
            out["scenario_draw"] = with_masks(drawn, n)
            out["_scenario_draw"] = np.ones(n, np.bool_)
        return with_masks(flat({k: v for k, v in out.items() if k[0] != "_"}), n) if self.numeric else out


def flat(values: dict, prefix: str = "") -> dict:
    """``values`` with each nested dict's entries as keys ``outer/inner`` (masks ``_key`` of the
    nested dicts left out)."""
    out: dict[str, Any] = {}
    for key, v in values.items():
        if isinstance(v, dict):
            out.update(flat({k: x for k, x in v.items() if k[0] != "_"}, f"{prefix}{key}/"))
        else:
            out[prefix + key] = v
    return out
