"""Calibration of the β–β̇ double-line stability region (paper Eq. 49-54) for our vehicle and tire.

The paper bounds the stable region by two parallel lines ``|β̇ + K1 A* (β − Δd)| = K2 B*`` and gives
no numbers. This script derives them from phase portraits of a nonlinear single-track model.

Model: constant speed v, states β (sideslip) and γ (yaw rate), front steer δ,
``β̇ = (F_yf cos δ + F_yr) cos β / (m v) − γ``, ``γ̇ = (a F_yf cos δ − b F_yr) / I_z``, slip
angles from the exact contact-point velocities (front wheel frame rotated by δ). Axle forces are
two of our tires, :func:`hubev_gym.plant.tire.tire_forces` with pure lateral slip (κ = 0) at the
static wheel loads (tabulated in α on a 0.03° grid per μ, interpolated so the integration is
vectorised); chassis of ``load_vehicle("default")``. Open loop: no load transfer, no traction
force, no yaw-moment control.

Phase portraits: a uniform grid of initial states over the operating window |β| ≤ 10°,
|β̇| ≤ 8 μ g / v (the stable band reaches ≈ 5.5 μ g / v, so both boundaries lie inside); γ₀ from β̇₀
by bisection (β̇ is monotone in γ); RK4, 20 ms steps, 8 s. *Unstable* = |β| passes 15° (the
simulator's default ``sideslip_limit_deg``); the result does not change with 10 ms steps or 15 s.

Fits (per μ, v; δ = 0, where the region is point-symmetric so Δd = 0):

* boundary ``|β̇ + A β| = B``: the band that classifies the grid best (max accuracy); this is the
  paper's instability boundary d_s. The accuracy and the range of slopes whose accuracy is within
  0.5 % of the best (the fit is flat in A) are printed;
* inner band ``B_in`` (same A): the widest band whose points are ≥ 99 % stable. ``B_in / B`` is the
  coordination coefficient ξ at which the coordination region starts on the guaranteed-stable set;
* shift: with A, B fixed, the Δd that classifies the δ ≠ 0 portraits best; Δd = c_d δ_f.

Paper form per design speed (the scenarios: 100 km/h on μ = 0.8, 40 → 60 km/h on μ = 0.2):
standard road μ = 1, A* = A(1, v), B* = B(1, v), K1 = μ^p1, K2 = μ^p2 (log least squares, K(1) = 1).

The simulated region is S-shaped on low μ (beyond the tire's peak slip both axles saturate and the
boundaries flatten), so a straight band is an approximation there; see the printed accuracies.

Run: ``python -m baselines.phase_plane_calibration [--plot out.png]`` (≈ 15 s).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from hubev_gym.config import GRAVITY_MPS2, load_vehicle
from hubev_gym.plant.tire import tire_constants, tire_forces
from hubev_gym.text_tables import HelpFormatter

MUS = (0.2, 0.4, 0.6, 0.8, 1.0)
SPEEDS_KMH = (40.0, 60.0, 80.0, 100.0)
DESIGN_SPEEDS_KMH = (100.0, 60.0)  # scenario 1 (mu 0.8, 100 km/h); scenario 2 (mu 0.2, 40 -> 60 km/h)
SHIFT_CASES = ((0.8, 100.0), (0.2, 60.0), (0.2, 40.0), (0.6, 80.0))  # (mu, km/h) for the delta sweep
DELTAS_DEG = (0.25, 0.5, 1.0, 1.5)  # delta < 0 mirrors (point symmetry)
MU_STANDARD = 1.0
BETA_WINDOW_DEG = 10.0
BETA_DOT_WINDOW_G = 8.0  # |β̇| window = this x μ g / v
BETA_LIMIT_DEG = 15.0  # diverged beyond this |β| (the simulator's default sideslip_limit_deg)
INNER_PRECISION = 0.99
_ALPHA = np.linspace(-1.2, 1.2, 4801)


class SingleTrack:
    """Nonlinear 2-DOF model at constant speed on road μ, axle forces from our tire (κ = 0)."""

    def __init__(self, mu: float, v_mps: float, delta_rad: float = 0.0, vehicle: str = "default"):
        veh = load_vehicle(vehicle)
        ch, tc = veh.chassis, tire_constants(veh.tire)
        fzf, _, fzr, _ = ch.static_wheel_loads_n
        self.m, self.a, self.b, self.iz = ch.mass_kg, ch.cg_to_front_axle_m, ch.cg_to_rear_axle_m, \
            ch.yaw_inertia_kgm2
        self.mu, self.v, self.delta = mu, v_mps, delta_rad
        self.fyf = np.array([2.0 * tire_forces(0.0, x, fzf, mu, tc)[1] for x in _ALPHA])
        self.fyr = np.array([2.0 * tire_forces(0.0, x, fzr, mu, tc)[1] for x in _ALPHA])

    def rhs(self, beta, gamma):
        v, d = self.v, self.delta
        vx, vy = v * np.cos(beta), v * np.sin(beta)
        vyf = vy + self.a * gamma
        alpha_f = np.arctan2(-vx * math.sin(d) + vyf * math.cos(d),
                             np.abs(vx * math.cos(d) + vyf * math.sin(d)))
        alpha_r = np.arctan2(vy - self.b * gamma, np.abs(vx))
        ff = np.interp(alpha_f, _ALPHA, self.fyf) * math.cos(d)
        fr = np.interp(alpha_r, _ALPHA, self.fyr)
        return (ff + fr) * np.cos(beta) / (self.m * v) - gamma, (self.a * ff - self.b * fr) / self.iz

    def equilibrium(self) -> tuple[float, float] | None:
        """Stable equilibrium (β, γ) by Newton from the kinematic guess, or None if there is none."""
        x = np.array([0.0, self.v * self.delta / (self.a + self.b)])
        for _ in range(50):
            f = np.array(self.rhs(x[0], x[1]), dtype=float)
            h = 1e-7
            jac = np.column_stack([(np.array(self.rhs(x[0] + h, x[1])) - f) / h,
                                   (np.array(self.rhs(x[0], x[1] + h)) - f) / h])
            x = x - np.linalg.solve(jac, f)
        ok = np.max(np.abs(self.rhs(x[0], x[1]))) < 1e-9 and np.max(np.linalg.eigvals(jac).real) < 0
        return (float(x[0]), float(x[1])) if ok and abs(x[0]) < 0.2 else None

    def gamma_for(self, beta, beta_dot):
        """γ with β̇(β, γ) = beta_dot (bisection, vectorised)."""
        lo, hi = np.full_like(beta, -4.0), np.full_like(beta, 4.0)
        for _ in range(45):
            mid = 0.5 * (lo + hi)
            above = self.rhs(beta, mid)[0] > beta_dot
            lo, hi = np.where(above, mid, lo), np.where(above, hi, mid)
        return 0.5 * (lo + hi)

    def window(self, n_beta: int = 61, n_beta_dot: int = 61):
        bd_w = BETA_DOT_WINDOW_G * self.mu * GRAVITY_MPS2 / self.v
        beta, beta_dot = np.meshgrid(np.radians(np.linspace(-BETA_WINDOW_DEG, BETA_WINDOW_DEG, n_beta)),
                                     np.linspace(-bd_w, bd_w, n_beta_dot))
        return beta.ravel(), beta_dot.ravel()

    def stable(self, beta, beta_dot, t_end: float = 8.0, dt: float = 0.02):
        """True where the trajectory from (β, β̇) keeps |β| ≤ BETA_LIMIT_DEG for t_end (RK4).
        Points are retired once decided (diverged, or within 0.2° / 0.01 rad/s of equilibrium)."""
        beta, beta_dot = np.atleast_1d(np.asarray(beta, float)), np.atleast_1d(np.asarray(beta_dot, float))
        out = np.ones(beta.shape, bool)
        eq = self.equilibrium()
        if eq is None:
            return ~out
        idx, b, g = np.arange(beta.size), beta.copy(), self.gamma_for(beta, beta_dot)
        lim = math.radians(BETA_LIMIT_DEG)
        for step in range(int(round(t_end / dt))):
            k1 = self.rhs(b, g)
            k2 = self.rhs(b + 0.5 * dt * k1[0], g + 0.5 * dt * k1[1])
            k3 = self.rhs(b + 0.5 * dt * k2[0], g + 0.5 * dt * k2[1])
            k4 = self.rhs(b + dt * k3[0], g + dt * k3[1])
            b = b + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            g = g + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            if step % 10 == 9:
                diverged = np.abs(b) > lim
                out[idx[diverged]] = False
                done = diverged | ((np.abs(b - eq[0]) < math.radians(0.2)) & (np.abs(g - eq[1]) < 0.01))
                idx, b, g = idx[~done], b[~done], g[~done]
                if idx.size == 0:
                    break
        return out


def _band_scan(beta, beta_dot, stable, slopes):
    """Per slope A: best half-width B of |β̇ + A β| ≤ B and its accuracy (sorted prefix sums)."""
    w = np.where(stable, 1.0, -1.0)
    res = []
    for a in slopes:
        s = np.abs(beta_dot + a * beta)
        o = np.argsort(s)
        gain = np.cumsum(w[o])
        k = int(np.argmax(gain))
        half = 0.5 * (s[o][k] + s[o][min(k + 1, s.size - 1)])
        res.append((a, half, (np.count_nonzero(~stable) + gain[k]) / s.size))
    return res


def fit_band(beta, beta_dot, stable) -> dict:
    """Max-accuracy symmetric double line |β̇ + A β| = B, the inner ≥ 99 %-stable band and the
    slope range within 0.5 % accuracy of the best."""
    slopes = np.linspace(0.0, 20.0, 801)
    scan = _band_scan(beta, beta_dot, stable, slopes)
    k = int(np.argmax([r[2] for r in scan]))
    a, half, acc = scan[k]
    near = [r[0] for r in scan if r[2] >= acc - 0.005]
    s = np.abs(beta_dot + a * beta)
    o = np.argsort(s)
    prec = np.cumsum(stable[o]) / np.arange(1, s.size + 1)
    k_in = int(np.nonzero(prec >= INNER_PRECISION)[0].max())
    return {"A": float(a), "B": float(half), "acc": float(acc), "A_range": (min(near), max(near)),
            "B_in": float(s[o][k_in])}


def fit_shift(beta, beta_dot, stable, a, half) -> tuple[float, float]:
    """Δd [rad] maximising the accuracy of |β̇ + A (β − Δd)| ≤ B with A, B fixed (plateau centre)."""
    shifts = np.radians(np.linspace(-4.0, 4.0, 801))
    acc = np.array([np.mean((np.abs(beta_dot + a * (beta - d)) <= half) == stable) for d in shifts])
    best = shifts[acc >= acc.max() - 1e-12]
    return float(np.mean(best)), float(acc.max())


def _exponent(mu, k):
    """p of K = μ^p through K(1) = 1 (least squares in log), and the max relative error."""
    mu, k = np.asarray(mu), np.asarray(k)
    p = float(np.sum(np.log(mu) * np.log(k)) / np.sum(np.log(mu) ** 2))
    return p, float(np.max(np.abs(mu ** p / k - 1)))


def _linear(mu, k):
    """(c0, c1) of K = c0 + c1 μ through K(1) = 1 (least squares), and the max relative error."""
    mu, k = np.asarray(mu), np.asarray(k)
    c1 = float(np.sum((mu - 1) * (k - 1)) / np.sum((mu - 1) ** 2))
    return (1.0 - c1, c1), float(np.max(np.abs((1.0 + c1 * (mu - 1)) / k - 1)))


def fit_phase_plane(mus=MUS, speeds_kmh=SPEEDS_KMH, design_speeds_kmh=DESIGN_SPEEDS_KMH,
                    shift_cases=SHIFT_CASES, deltas_deg=DELTAS_DEG, vehicle: str = "default") -> dict:
    """All phase portraits and fits. Returns ``table[(mu, v_kmh)]`` (A, B, acc, A_range, B_in),
    ``paper[v_kmh]`` (A_star, B_star, power-law exponents p1, p2 and linear K coefficients with their
    max errors, xi_in = B_in / B per μ), ``shifts`` and ``c_d``."""
    table = {}
    for mu in mus:
        for vk in speeds_kmh:
            m = SingleTrack(mu, vk / 3.6, 0.0, vehicle)
            beta, beta_dot = m.window()
            table[(mu, vk)] = fit_band(beta, beta_dot, m.stable(beta, beta_dot))
    paper = {}
    low = [mu for mu in mus if mu != MU_STANDARD]
    for vk in design_speeds_kmh:
        std = table[(MU_STANDARD, vk)]
        k1 = [table[(mu, vk)]["A"] / std["A"] for mu in low]
        k2 = [table[(mu, vk)]["B"] / std["B"] for mu in low]
        (p1, e1), (p2, e2) = _exponent(low, k1), _exponent(low, k2)
        (l1, le1), (l2, le2) = _linear(low, k1), _linear(low, k2)
        paper[vk] = {"A_star": std["A"], "B_star": std["B"], "p1": p1, "p2": p2, "err_K1": e1, "err_K2": e2,
                     "K1_lin": l1, "K2_lin": l2, "err_K1_lin": le1, "err_K2_lin": le2,
                     "xi_in": {mu: table[(mu, vk)]["B_in"] / table[(mu, vk)]["B"] for mu in mus}}
    shifts = []
    for mu, vk in shift_cases:
        ref = table[(mu, vk)]
        for dd in deltas_deg:
            m = SingleTrack(mu, vk / 3.6, math.radians(dd), vehicle)
            eq = m.equilibrium()
            if eq is None:
                continue
            beta, beta_dot = m.window(161, 41)
            d, acc = fit_shift(beta, beta_dot, m.stable(beta, beta_dot), ref["A"], ref["B"])
            shifts.append({"mu": mu, "v_kmh": vk, "delta_deg": dd, "dd_deg": math.degrees(d), "acc": acc,
                           "beta_eq_deg": math.degrees(eq[0])})
    dl = np.radians([s["delta_deg"] for s in shifts])
    dd = np.radians([s["dd_deg"] for s in shifts])
    c_d = float(np.sum(dl * dd) / np.sum(dl * dl))
    resid = float(np.sqrt(np.mean((dd - c_d * dl) ** 2)))
    return {"table": table, "paper": paper, "shifts": shifts, "c_d": c_d, "c_d_rms_deg": math.degrees(resid)}


def band_ratio(beta, beta_dot, mu, delta_rad, paper_cal: dict, c_d: float) -> float:
    """|β̇ + K1 A* (β − Δd)| / (K2 B*) with a paper-form calibration (1 = on the boundary)."""
    a = mu ** paper_cal["p1"] * paper_cal["A_star"]
    b = mu ** paper_cal["p2"] * paper_cal["B_star"]
    return abs(beta_dot + a * (beta - c_d * delta_rad)) / b


def _plot(path: str, res: dict) -> None:
    """Phase portraits (initial states coloured by outcome) with the fitted boundary and inner band,
    one panel per (μ, v) case, one legend (the colour key) under them."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    cases = [(0.2, 40.0), (0.2, 60.0), (0.8, 100.0), (1.0, 100.0)]
    fig = Figure(figsize=(4.6 * len(cases), 5.0), layout="constrained")
    FigureCanvasAgg(fig)
    axs = fig.subplots(1, len(cases))
    for ax, (mu, vk) in zip(axs, cases, strict=True):
        m = SingleTrack(mu, vk / 3.6)
        beta, beta_dot = m.window(81, 81)
        st = m.stable(beta, beta_dot)
        ax.scatter(np.degrees(beta), beta_dot, c=np.where(st, "tab:blue", "tab:red"), s=3, lw=0)
        r = res["table"][(mu, vk)]
        x = np.radians(np.array([-BETA_WINDOW_DEG, BETA_WINDOW_DEG]))
        for sgn in (1, -1):
            ax.plot(np.degrees(x), -r["A"] * x + sgn * r["B"], "k-", lw=1.5)
            ax.plot(np.degrees(x), -r["A"] * x + sgn * r["B_in"], "k--", lw=1.2)
        ax.set_title(rf"$\mu$ = {mu:g}, {vk:.0f} km/h" "\n" rf"$A$ = {r['A']:.2f} 1/s, "
                     rf"$B$ = {r['B']:.3f} rad/s, $B_\mathrm{{in}}$ = {r['B_in']:.3f} rad/s",
                     fontsize="medium")
        ax.set_xlabel(r"Initial sideslip angle $\beta_0$ [deg]")
        ax.set_ylabel(r"Initial sideslip rate $\dot\beta_0$ [rad/s]")
        ax.set_ylim(beta_dot.min(), beta_dot.max())
        ax.grid(True, alpha=0.3)
    key = [Line2D([], [], ls="none", marker="o", ms=5, color="tab:blue"),
           Line2D([], [], ls="none", marker="o", ms=5, color="tab:red"),
           Line2D([], [], color="black", lw=1.5), Line2D([], [], color="black", ls="--", lw=1.2)]
    fig.legend(key, ["stable initial state (simulated, open loop)",
                     rf"diverges ($|\beta| > {BETA_LIMIT_DEG:g}°$ within 8 s)",
                     r"fitted boundary $|\dot\beta + A\beta| = B$ (max. accuracy)",
                     rf"inner band $|\dot\beta + A\beta| = B_\mathrm{{in}}$ "
                     rf"(≥ {INNER_PRECISION:.0%} stable)"],
               loc="outside lower center", ncols=4, fontsize="medium")
    fig.suptitle(r"Phase portraits of the nonlinear single-track model ($\delta_f = 0$) "
                 r"and the fitted Eq. 49 band")
    fig.savefig(path, dpi=90)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(formatter_class=HelpFormatter, description=__doc__.splitlines()[0])
    ap.add_argument("--plot", metavar="PNG", help="save phase portraits with the fitted lines")
    args = ap.parse_args(argv)
    res = fit_phase_plane()
    print(f"delta = 0, window |beta| <= {BETA_WINDOW_DEG:.0f} deg, "
          f"|beta_dot| <= {BETA_DOT_WINDOW_G:.0f} mu g/v")
    print("  mu  v[km/h]  A[1/s] (A within 0.5% acc)  B[rad/s]  B/A[deg]  acc    B_in   B_in/B")
    for (mu, vk), r in res["table"].items():
        print(f"  {mu:.1f}  {vk:5.0f}   {r['A']:6.3f} ({r['A_range'][0]:5.2f}-{r['A_range'][1]:5.2f})   "
              f"{r['B']:7.4f}   {math.degrees(r['B'] / r['A']):6.2f}   {r['acc']:.3f}  {r['B_in']:.4f}  "
              f"{r['B_in'] / r['B']:.2f}")
    for vk, p in res["paper"].items():
        print(f"paper form at {vk:.0f} km/h (standard road mu = {MU_STANDARD}): A* = {p['A_star']:.3f} 1/s, "
              f"B* = {p['B_star']:.4f} rad/s, K1 = mu^{p['p1']:.3f} (max err {p['err_K1']:.1%}), "
              f"K2 = mu^{p['p2']:.3f} (max err {p['err_K2']:.1%})")
        print(f"  linear: K1 = {p['K1_lin'][0]:.3f} + {p['K1_lin'][1]:.3f} mu "
              f"(max err {p['err_K1_lin']:.1%}), "
              f"K2 = {p['K2_lin'][0]:.3f} + {p['K2_lin'][1]:.3f} mu (max err {p['err_K2_lin']:.1%}); "
              "B_in/B: " + ", ".join(f"{m:.1f}:{x:.2f}" for m, x in p["xi_in"].items()))
    print(f"shift Delta_d = c_d delta_f: c_d = {res['c_d']:.3f} (rms residual {res['c_d_rms_deg']:.3f} deg)")
    for s in res["shifts"]:
        print(f"  mu {s['mu']:.1f} {s['v_kmh']:3.0f} km/h delta {s['delta_deg']:+.2f} deg: Delta_d "
              f"{s['dd_deg']:+.3f} deg ({s['dd_deg'] / s['delta_deg']:.2f} delta), beta_eq "
              f"{s['beta_eq_deg']:+.3f} deg, acc {s['acc']:.3f}")
    for beta_deg, bdot, mu, vk in ((1.0, 0.0, 0.8, 100.0), (8.0, 0.1, 0.2, 60.0), (8.0, 0.0, 0.2, 60.0),
                                   (3.0, 0.0, 0.2, 60.0), (3.0, 0.1, 0.2, 60.0), (8.0, -0.3, 0.2, 60.0)):
        r = band_ratio(math.radians(beta_deg), bdot, mu, 0.0, res["paper"][vk], res["c_d"])
        sim = SingleTrack(mu, vk / 3.6).stable(math.radians(beta_deg), bdot)[0]
        print(f"beta {beta_deg:4.1f} deg, beta_dot {bdot:+.2f} rad/s, mu {mu}, {vk:.0f} km/h: "
              f"ratio {r:.3f}   (simulated: {'stable' if sim else 'diverges'})")
    if args.plot:
        _plot(args.plot, res)
        print(f"wrote {args.plot}")


if __name__ == "__main__":
    main()
