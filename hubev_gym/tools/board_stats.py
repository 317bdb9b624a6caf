"""The leaderboard's statistics: intervals, the ranking rule, energy against the oracle, and the
pooling of a configuration's training seeds (:mod:`hubev_gym.tools.leaderboard` prints them).

Every metric declares its **support** (:data:`SUPPORTS`), and its 95 % interval follows from it:

- ``binary`` (completion, within bounds; 0/1 per episode): the share of episodes with the Wilson
  95 % score interval (:func:`wilson_interval`), inside [0, 1] and finite at 0/n and n/n, with
  close to nominal coverage down to a few episodes (Brown, Cai & DasGupta 2001); at any n.
- ``nonnegative`` (losses, idle drag, slip work, |β|, |γ − γ_d|, slip, deviations, counts, ms per
  step): the **expanded percentile bootstrap** interval of the mean (:func:`bootstrap_ci95`;
  Hesterberg 2015, The American Statistician 69(4); ``CI.percentile(expand = TRUE)`` of his R
  package ``resample``). Its endpoints are quantiles of the means of resamples of the data, so
  they lie in [min x, max x]: never below 0 for non-negative data, and asymmetric where the data
  are skewed (a long right tail gives a long upper arm), as the mean of a skewed non-negative
  quantity is. Clipping a symmetric interval at 0 is not sound: the symmetric shape is what is
  wrong (for right-skewed data its upper arm is too short, where most of its misses fall), the
  clip leaves that as it is, and its lower end 0 is where the formula crossed 0, not a value
  the data support (a true mean of 0 needs every episode at 0). The plain percentile interval is
  too narrow at small n (the plug-in variance lacks the n/(n − 1) factor, and it uses normal
  rather than t quantiles); the expansion takes the percentile interval at the level whose
  normal quantile is √(n/(n − 1)) t_{n−1} (:func:`expanded_level`), which corrects both and
  keeps the range property. Coverage of the mean of Exp(1) at n = 20: 0.928 (Student t 0.921,
  plain percentile 0.907, BCa 0.917; 20 000 simulated samples); of a normal mean, 95 %.
  Deterministic: the resamples come from :data:`BOOTSTRAP_SEED` (scipy.stats.bootstrap), the
  same for every call, so a board is bit-reproducible with the same numpy and scipy.
- ``real`` (signed: return; net battery energy and Wh/km, which regeneration can make negative):
  the mean ± the half-width of its 95 % Student-t interval (:func:`mean_ci95`).
- **Minimum n** (:data:`MIN_N` = 6) for the intervals of the continuous metrics; with fewer
  samples none is computed and the table shows the mean with ``(n=3)``. Any interval that stays
  inside the sample's range, as one that respects the support must, misses the mean (= median)
  of a continuous symmetric distribution with probability 2·2⁻ⁿ (every sample on one side):
  25 % at n = 3, 6.25 % at n = 5, 3.1 % at n = 6; so 95 % is unreachable below 6. There the
  Student-t interval rests only on a normality that 5 samples cannot check, and its t quantile
  (4.30 at n = 3) makes it mostly width: e.g. 1.99 ± 8.58 kJ of idle drag over 3 episodes.
- **Deterministic scenario** (:attr:`hubev_gym.envs.HubEVEnv.deterministic`: every seed the same
  episode): one policy's repeated episode is one observation, so its row shows no interval
  (``deterministic`` in the entry; the numbers stay in the JSON). A configuration's training seeds
  are real samples: its intervals there are over the per-seed values, n = the seeds
  (:func:`combine_seeds`). Wall time (``ctrl ms/step``) is no part of the episode: it keeps its
  interval over the episodes.
- Ranking (:func:`rank`): policies that complete every episode first, by within-bounds share
  (higher), then battery energy (lower); then the others by completion rate, then within-bounds
  share, never by energy; ties share a rank and are listed by name.
- ``motor loss vs oracle %`` (:func:`add_vs_oracle`): 100 (L − L_oracle)/L_oracle, L the mean
  motor loss over the env seeds both completed; ``None`` for a policy that failed an episode.
- A configuration (:func:`combine_seeds`): one row from several training seeds' entries.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Collection, Sequence
from fractions import Fraction

import numpy as np
from scipy import stats

Z95 = float(stats.norm.ppf(0.975))
CONFIDENCE = 0.95
BINARY, NONNEGATIVE, REAL = "binary", "nonnegative", "real"
SUPPORTS = (BINARY, NONNEGATIVE, REAL)
"""A metric's support: 0/1 per episode, [0, ∞), or the real line (module docstring)."""
MIN_N = 6
"""Fewest samples for the interval of a continuous metric (module docstring)."""
BOOTSTRAP_RESAMPLES = 9999
BOOTSTRAP_SEED = 0
BOOTSTRAP_BATCH = 1000
"""Resamples drawn per batch: bounds the memory (batch × n) and fixes the random stream."""
INTERVAL_SUFFIXES = ("_lo", "_hi", "_ci95", "_n", "_count")
"""The keys of a metric's interval (and its sample count) in an entry."""
ORACLE = "exact_loss"
"""The registered name of the motor-loss oracle (baselines/exact_loss.py) the board compares to."""
VS_ORACLE = "motor_loss_vs_oracle_pct"
SPREAD = ("completed", "within_bounds", "battery_energy_kj", "motor_loss_kj", VS_ORACLE)
"""Keys whose spread over training seeds (min and max of the per-seed values) a configuration
reports as ``<key>_seed_min`` / ``<key>_seed_max``."""
_RNG_KEYWORD = "rng" if "rng" in inspect.signature(stats.bootstrap).parameters else "random_state"


def mean_ci95(values: Sequence[float]) -> tuple[float, float]:
    """Mean and the half-width of its 95 % Student-t confidence interval (NaN for one value)."""
    x = np.asarray(values, dtype=float)
    mean = float(np.mean(x))
    if len(x) < 2:
        return mean, math.nan
    half = float(stats.t.ppf(0.975, len(x) - 1) * np.std(x, ddof=1) / math.sqrt(len(x)))
    return mean, half


def expanded_level(n: int, confidence: float = CONFIDENCE) -> float:
    """The confidence level at which the percentile bootstrap of a mean of ``n`` samples is taken
    to give a ``confidence`` interval (Hesterberg 2015): 1 − 2 Φ(√(n/(n − 1)) t_{n−1}((1 − c)/2));
    0.968 at n = 20, 0.995 at n = 6, → ``confidence`` as n grows."""
    if n < 2:
        raise ValueError(f"expanded_level: need n >= 2, got {n}")
    t = stats.t.ppf((1.0 - confidence) / 2.0, n - 1)
    return float(1.0 - 2.0 * stats.norm.cdf(math.sqrt(n / (n - 1)) * t))


def bootstrap_ci95(values: Sequence[float]) -> tuple[float, float]:
    """The 95 % expanded percentile bootstrap interval (lo, hi) of the mean of ``values``
    (module docstring): scipy.stats.bootstrap, percentile method at :func:`expanded_level`,
    :data:`BOOTSTRAP_RESAMPLES` resamples from :data:`BOOTSTRAP_SEED`. Inside [min, max] of the
    values (up to round-off), so inside any interval that holds them all ([0, ∞) for
    non-negative data: exactly, a mean of non-negative numbers is one); (mean, mean) for constant
    values; NaN for fewer than two."""
    x = np.asarray(values, dtype=float)
    if len(x) < 2:
        return math.nan, math.nan
    if np.all(x == x[0]):  # the mean itself, as computed (np.mean of [0.8] * 6 is 0.7999...)
        return float(np.mean(x)), float(np.mean(x))
    res = stats.bootstrap((x,), np.mean, n_resamples=BOOTSTRAP_RESAMPLES, batch=BOOTSTRAP_BATCH,
                          vectorized=True, method="percentile", confidence_level=expanded_level(len(x)),
                          **{_RNG_KEYWORD: np.random.default_rng(BOOTSTRAP_SEED)})
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def metric_stats(values: Sequence[float], key: str, support: str) -> dict:
    """A metric's statistics over samples ``values`` by its support (module docstring): ``binary``
    as :func:`rate_stats`; otherwise ``<key>_mean``, ``<key>_n`` and the 95 % interval
    ``<key>_lo``/``<key>_hi`` (bootstrap for ``nonnegative``; Student t for ``real``, with its
    half-width ``<key>_ci95``), NaN below :data:`MIN_N` samples."""
    if support == BINARY:
        return rate_stats([{key: v} for v in values], key)
    if support not in SUPPORTS:
        raise ValueError(f"metric {key!r}: support {support!r} is not one of {SUPPORTS}")
    x = np.asarray(values, dtype=float)
    mean, n = float(np.mean(x)), len(x)
    out: dict = {f"{key}_mean": mean, f"{key}_n": n}
    if support == NONNEGATIVE:
        out[f"{key}_lo"], out[f"{key}_hi"] = bootstrap_ci95(x) if n >= MIN_N else (math.nan, math.nan)
    else:
        half = mean_ci95(x)[1] if n >= MIN_N else math.nan
        out[f"{key}_lo"], out[f"{key}_hi"], out[f"{key}_ci95"] = mean - half, mean + half, half
    return out


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % by default), as fractions in [0, 1]:
    (p̂ + z²/2n ± z √(p̂(1 − p̂)/n + z²/4n²)) / (1 + z²/n). Never outside [0, 1], finite at 0 and n
    successes (unlike the Student-t interval of a mean)."""
    if trials < 1 or not 0 <= successes <= trials:
        raise ValueError(f"wilson_interval: need 0 <= successes <= trials and trials >= 1, "
                         f"got {successes}/{trials}")
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def rate_stats(rows: list[dict], key: str) -> dict:
    """``<key>_count``, ``<key>_n``, ``<key>_mean`` (%), ``<key>_lo``/``<key>_hi`` (Wilson 95 %, %)
    of the 0/1 episode values ``row[key]``."""
    k, n = sum(bool(r[key]) for r in rows), len(rows)
    lo, hi = wilson_interval(k, n)
    return {f"{key}_count": k, f"{key}_n": n, f"{key}_mean": 100.0 * k / n,
            f"{key}_lo": 100.0 * lo, f"{key}_hi": 100.0 * hi}


def _share(e: dict, key: str) -> Fraction:
    return Fraction(e[f"{key}_count"], e[f"{key}_n"])


def ranking_key(completed: Fraction, safe: Fraction, energy_kj: float) -> tuple:
    """Sort key of the ranking rule (module docstring) from the completion share, the share of
    a safety criterion (within bounds; a suite family's pass) and the mean battery energy (kJ):
    energy only orders policies that complete every episode."""
    if completed == 1:
        return (0, -safe, energy_kj)
    return (1, -completed, -safe)


def rank_key(e: dict) -> tuple:
    """:func:`ranking_key` of a board entry, from its exact shares (counts), so equal rates tie
    whatever the number of episodes."""
    return ranking_key(_share(e, "completed"), _share(e, "within_bounds"), e["battery_energy_kj_mean"])


def rank(entries: list[dict]) -> list[dict]:
    """Entries of one env sorted by the ranking rule, with ``rank`` (ties share the rank and are
    listed by name) and ``rank_shared`` (another entry has the same rank)."""
    ordered = sorted(sorted(entries, key=lambda e: e["policy"]), key=rank_key)
    for i, e in enumerate(ordered):
        e["rank"] = ordered[i - 1]["rank"] if i and rank_key(e) == rank_key(ordered[i - 1]) else i + 1
    counts = {r: sum(e["rank"] == r for e in ordered) for r in {e["rank"] for e in ordered}}
    for e in ordered:
        e["rank_shared"] = counts[e["rank"]] > 1
    return ordered


def vs_oracle_pct(rows: list[dict], oracle_rows: list[dict]) -> float | None:
    """100 (L − L_oracle)/L_oracle, L the mean ``motor_loss_kj`` over the env seeds where both
    completed (paired by ``seed``); ``None`` if the policy failed an episode (its loss covers a
    shorter run) or no seed is paired."""
    if not all(r["completed"] for r in rows):
        return None
    oracle = {r["seed"]: r["motor_loss_kj"] for r in oracle_rows if r["completed"]}
    paired = [r for r in rows if r["seed"] in oracle]
    if not paired:
        return None
    loss = float(np.mean([r["motor_loss_kj"] for r in paired]))
    ref = float(np.mean([oracle[r["seed"]] for r in paired]))
    if ref <= 0.0:
        raise ValueError(f"oracle motor loss {ref} kJ over seeds {[r['seed'] for r in paired]}: "
                         "must be > 0 to compare against")
    return 100.0 * (loss - ref) / ref


def add_vs_oracle(entries: list[dict]) -> bool:
    """Set :data:`VS_ORACLE` on every entry of one env (a configuration: the mean over its
    training seeds, each paired with the oracle, and the seeds' spread) if the oracle is among
    them; returns whether it was."""
    oracle = next((e for e in entries if e["policy_spec"] == ORACLE), None)
    if oracle is None:
        return False
    for e in entries:
        seeds = e.get("per_seed")
        if seeds is None:
            e[VS_ORACLE] = vs_oracle_pct(e["episode_rows"], oracle["episode_rows"])
            continue
        values = [vs_oracle_pct([r for r in e["episode_rows"] if r["training_seed"] == s["training_seed"]],
                                oracle["episode_rows"]) for s in seeds]
        for s, v in zip(seeds, values, strict=True):
            s[VS_ORACLE] = v
        known = None if any(v is None for v in values) else values
        e[VS_ORACLE] = None if known is None else float(np.mean(known))
        e[f"{VS_ORACLE}_seed_min"] = None if known is None else min(known)
        e[f"{VS_ORACLE}_seed_max"] = None if known is None else max(known)
    return True


def combine_seeds(seed_entries: list[tuple[int, dict]], stats_of: Callable[[list[dict]], dict],
                  pooled: Collection[str] = ()) -> dict:
    """One entry for a configuration from its training seeds' scored entries
    [(training seed, entry)], evaluated on the same env seeds. ``stats_of(rows)`` gives an
    entry's statistics from episode rows (:func:`hubev_gym.tools.leaderboard.episode_stats`).

    Each metric's ``_mean`` is the mean over training seeds of each seed's per-episode mean;
    intervals (:data:`INTERVAL_SUFFIXES`, by each metric's support) are over the pooled episodes,
    except where every seed's episodes are one repeated episode (each seed ``deterministic``):
    there the episodes are copies and the seeds the only samples, so the intervals are over one
    episode per seed (n = the number of seeds; a rate is the share of seeds), except for the
    metrics in ``pooled`` (wall time), which stay over the pooled episodes. The :data:`SPREAD`
    keys also get ``_seed_min``/``_seed_max`` over the seeds. The pooled ``episode_rows`` carry
    their ``training_seed``; ``per_seed`` keeps each seed's means."""
    seeds = [e["seeds"] for _, e in seed_entries]
    if any(s != seeds[0] for s in seeds):
        raise ValueError(f"training seeds evaluated on different env seeds: {seeds}")
    rows = [{**r, "training_seed": s} for s, e in seed_entries for r in e["episode_rows"]]
    first = seed_entries[0][1]
    statistics = ("_mean", *INTERVAL_SUFFIXES)
    out = {**{k: v for k, v in first.items() if not k.endswith(statistics)}, **stats_of(rows)}
    means = [k for k in first if k.endswith("_mean")]
    for key in means:
        out[key] = float(np.mean([e[key] for _, e in seed_entries]))
    for key in SPREAD:
        if f"{key}_mean" in first:
            values = [e[f"{key}_mean"] for _, e in seed_entries]
            out[f"{key}_seed_min"], out[f"{key}_seed_max"] = min(values), max(values)
    out["episodes"] = len(rows)
    out["wall_time_s"] = sum(e["wall_time_s"] for _, e in seed_entries)
    out["failures"] = sorted({f for _, e in seed_entries for f in e["failures"]})
    out["deterministic"] = all(e["deterministic"] for _, e in seed_entries)
    if out["deterministic"]:  # each seed repeats one episode: the seeds are the only samples
        over_seeds = stats_of([e["episode_rows"][0] for _, e in seed_entries])
        for key, value in over_seeds.items():
            metric, _, suffix = key.rpartition("_")
            if f"_{suffix}" in INTERVAL_SUFFIXES and metric not in pooled and f"{metric}_mean" in out:
                out[key] = value
    out["training_seeds"] = [s for s, _ in seed_entries]
    out["per_seed"] = [{"training_seed": s, "policy_spec": e["policy_spec"], "wall_time_s": e["wall_time_s"],
                        **{k: e[k] for k in means}} for s, e in seed_entries]
    out["episode_rows"] = rows
    return out


def goal_figures(board: dict[str, list[dict]], policy: str, held_out: str, paper: list[str],
                 reference: str = "reference", oracle: str = "exact_loss") -> dict:
    """Issue 12's goal figure for one board row ``policy``: on ``held_out`` its completion rate
    [%], motor loss and battery energy relative to the ``reference`` row's [%] (negative = less;
    ``_seed_min``/``_seed_max`` over training seeds for a configuration), and the share of the
    reference-to-oracle motor-loss gap it closes [%] (100 = the oracle's loss, 0 = the
    reference's); on each ``paper`` env its within-bounds rate [%]."""
    def row(env: str, name: str) -> dict:
        found = [e for e in board[env] if e["policy"] == name]
        if not found:
            raise ValueError(f"{env}: no board row {name!r}")
        return found[0]

    e, ref, orc = row(held_out, policy), row(held_out, reference), row(held_out, oracle)
    out = {"completed_pct": e["completed_mean"],
           "paper_within_bounds_pct": [row(env, policy)["within_bounds_mean"] for env in paper]}
    for key, name in (("motor_loss_kj", "motor_loss_vs_reference_pct"),
                      ("battery_energy_kj", "battery_vs_reference_pct")):
        base = ref[f"{key}_mean"]
        for suffix in ("_mean", "_seed_min", "_seed_max"):
            if f"{key}{suffix}" in e:
                out[name + suffix.replace("_mean", "")] = 100.0 * (e[f"{key}{suffix}"] / base - 1.0)
    gap = ref["motor_loss_kj_mean"] - orc["motor_loss_kj_mean"]
    out["oracle_gap_closed_pct"] = 100.0 * (ref["motor_loss_kj_mean"] - e["motor_loss_kj_mean"]) / gap
    return out
