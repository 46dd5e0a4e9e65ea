"""Proposition ``prop:cann_bv_2d_main``: CANN finite-response bias -alpha Delta with alpha = exp(-beta T),
covariance Sigma_C (Eq. ``eq:sigma_C_2d_main``), the variance ratio kappa-bar (Eq. ``eq:variance_ratio_main``)
with its sufficient bound on a (Eq. ``eq:variance_ratio_bound_main``), and the cross-covariance factor
chi_AC (Eq. ``eq:sac_chi_appendix``).

One-step setting: the bump starts at x0 = x1 - Delta (the stationary bump), the drive is
I_ext = S_A = f* + delta_n centred at x1 (the paper's aligned formulation), the CANN runs one frame
(T = L dt Euler steps, drive held), and the bump centre is decoded by ``bump_centre``.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import torch

from htnn.cann import CANNParams
from htnn.theory import ann
from htnn.theory.common import (
    DTYPE,
    Result,
    Settings,
    Setup,
    bootstrap_se,
    bump_at,
    bump_centre,
    check_bool,
    check_close,
    derived_constants,
    gaussian_map,
    make_cann,
    mean_se,
    paper_constants,
    spread,
    wrap,
)

# The re-derived constants (the gated ``derived`` set) model the bump under an M ~ 1 drive as the stationary
# Gaussian with the driven peak amplitude (``driven_amplitude``) in place of U0: the driven bump is slightly
# wider than U0 exp(-d^2 / 4a^2), a 2% approximation of that amplitude. It is propagated into every derived
# prediction as a modelling tolerance (U_driven -/+ 2%, ``derived_driven``); the deterministic alpha row
# measures the actual error (0.4% in beta).
DERIVED_TOL = 0.02
DELTA_FRAC = 0.1  # |Delta| / a in the in-regime Monte-Carlo (Assumption assump:cann_modal_reduction)


def delta_vector(params: CANNParams, frac: float) -> torch.Tensor:
    """Delta of length frac * a along the diagonal (both axes move)."""
    d = frac * params.a / math.sqrt(2.0)
    return torch.tensor([[d, d]], dtype=DTYPE)


def cann_estimate(
    params: CANNParams, x1: torch.Tensor, delta: torch.Tensor, drive: torch.Tensor
) -> torch.Tensor:
    """e_C = x_C - x1 (wrapped, B x 2) after one frame from the bump at x1 - Delta under ``drive``."""
    cann = make_cann(params)
    U = cann.run(bump_at(cann, x1 - delta), drive)
    return wrap(bump_centre(U) - x1)


def residual_fraction(params: CANNParams, setup: Setup, frac: float) -> float:
    """alpha_sim = -<Bias_C, Delta> / |Delta|^2 for the noise-free drive f* (deterministic)."""
    x1 = ann.target(params, 1)
    delta = delta_vector(params, frac)
    e = cann_estimate(params, x1, delta, gaussian_map(params.n, x1, setup.rho, setup.M))
    return float(-(e * delta).sum() / (delta * delta).sum())


@functools.lru_cache(maxsize=32)
def driven_amplitude(params: CANNParams, setup: Setup, steps: int = 300) -> float:
    """Peak of the stationary bump under the centred drive f* (solved by relaxation): the amplitude the
    centre dynamics actually sees at M ~ 1 (informational, see ``run``)."""
    cann = make_cann(params)
    c = ann.target(params, 1)
    return float(cann.run(bump_at(cann, c), gaussian_map(params.n, c, setup.rho, setup.M), steps).max())


def one_step_samples(setup: Setup, params: CANNParams, frac: float, batch: int, gen: torch.Generator) -> dict:
    """Shared Monte-Carlo of Props 1-2 and Thm 1: the same S_A drives the ANN and the CANN estimators."""
    S, x1, eA = ann.ann_errors(setup, params, batch, gen)
    delta = delta_vector(params, frac)
    eC = cann_estimate(params, x1, delta.expand_as(x1), S)
    return {"eA": eA.numpy(), "eC": eC.numpy(), "delta": delta.numpy()[0]}


def moments(eA: np.ndarray, eC: np.ndarray) -> dict[str, float]:
    cA, cC = eA - eA.mean(0), eC - eC.mean(0)
    n = len(eA)
    f = n / (n - 1)
    sA, sC, sAC = (cA**2).sum(1).mean() * f, (cC**2).sum(1).mean() * f, (cA * cC).sum(1).mean() * f
    return {"s_A": sA, "s_C": sC, "s_AC": sAC, "kappa": math.sqrt(sC / sA), "chi": sAC / math.sqrt(sA * sC)}


def derived_driven(setup: Setup, params: CANNParams) -> tuple[dict, dict, dict]:
    """The re-derived constants at the driven amplitude (the gated ``derived`` set for M ~ 1 drives), and
    the same at U_driven (1 -/+ DERIVED_TOL): the spread is the modelling tolerance of that substitution."""
    U_dr = driven_amplitude(params, setup)
    return tuple(
        derived_constants(setup, params, U0=U_dr * f) for f in (1.0, 1.0 - DERIVED_TOL, 1.0 + DERIVED_TOL)
    )


def run(
    settings: Settings, gen: torch.Generator, params: CANNParams | None = None, samples: dict | None = None
):
    params = params or CANNParams()
    setup = Setup()
    pc = paper_constants(setup, params)
    dc = derived_constants(setup, params)
    dd, dlo, dhi = derived_driven(setup, params)
    U_dr = dd["U0"]
    T, L, dt = pc["T"], params.steps, params.dt
    rng = np.random.default_rng(int(torch.randint(0, 2**31, (1,), generator=gen)))
    checks = []

    def sp(key: str) -> float:
        return spread(lambda c: c[key], dd, dlo, dhi)

    # --- bias: residual fraction alpha, deterministic (no Monte-Carlo error) -------------------------
    a_sim = residual_fraction(params, setup, DELTA_FRAC)
    a_half = residual_fraction(params, setup, DELTA_FRAC / 2)
    # Modelling tolerance for the leading-order alpha: (i) the O((Delta/a)^2) remainder, estimated by
    # Richardson from Delta and Delta/2 (x 4/3); (ii) paper: explicit Euler vs the continuous-time
    # exp(-beta T): (1 - beta dt)^L differs from exp(-beta T) by O(beta^2 dt T) -- a property of the shipped
    # dt = 1 discretisation, not an error of the paper's formula, so it is allowed for. The derived alpha is
    # the Euler factor itself; its modelling tolerance is instead the driven-amplitude substitution
    # (U_driven -/+ DERIVED_TOL propagated, see ``derived_driven``).
    tol_delta = abs(a_sim - a_half) * 4 / 3
    tol_euler = abs(math.exp(-pc["beta"] * T) - (1 - pc["beta"] * dt) ** L)
    checks.append(
        check_close(
            "Prop2",
            "alpha = exp(-beta T) (residual fraction)",
            pc["alpha"],
            a_sim,
            0.0,
            model_tol=tol_delta + tol_euler,
            theory_derived=dd["alpha"],
            model_tol_derived=tol_delta + sp("alpha"),
            note=f"|Delta|={DELTA_FRAC}a, no noise; tol: O(Delta^2) {tol_delta:.1e} + Euler {tol_euler:.1e} "
            f"(paper) / U_driven {sp('alpha'):.1e} (derived: (1 - beta dt)^L, U0 {dc['U0']:.3f} -> "
            f"driven {U_dr:.3f})",
        )
    )
    beta_sim = (1 - a_sim ** (1 / L)) / dt  # invert the Euler factor (1 - beta dt)^L
    checks.append(
        check_close(
            "Prop2",
            "beta (1/step), from alpha_sim",
            pc["beta"],
            beta_sim,
            0.0,
            model_tol=pc["beta"] * tol_delta / max(1 - a_sim, 1e-12),
            theory_derived=dd["beta"],
            model_tol_derived=dd["beta"] * tol_delta / max(1 - a_sim, 1e-12) + sp("beta"),
            note="paper 8 M a^2 rho^2 / (tau U0 (rho^2 + 2a^2)^2); derived 9 M a^2 rho^2 / (2 tau U (a^2 + "
            "rho^2)^2) at the driven U",
        )
    )
    # The weak-stimulus limit isolates the projection constant from amplitude effects (U0 itself applies):
    # the cleanest measure of how far the paper's projection is off. Informational (not a paper equation).
    weak = Setup(M=0.02)
    a_w = residual_fraction(params, weak, DELTA_FRAC)
    beta_w = (1 - a_w ** (1 / L)) / dt
    bw_p, bw_d = paper_constants(weak, params)["beta"], derived_constants(weak, params)["beta"]
    checks.append(
        check_close(
            "Prop2",
            "weak drive M=0.02: beta (1/step)",
            bw_p,
            beta_w,
            0.0,
            model_tol=0.01 * bw_p,
            theory_derived=bw_d,
            model_tol_derived=0.01 * bw_d,  # O(M / U0) = 2e-3 amplitude change, O(beta dt) Euler inversion
            gating=False,
            note=f"informational: sim/paper {beta_w / bw_p:.4f}, sim/derived {beta_w / bw_d:.4f}",
            ratio_paper=beta_w / bw_p,
            ratio_derived=beta_w / bw_d,
        )
    )

    # --- Monte-Carlo: noise is zero-mean for the bias; Sigma_C, kappa-bar, chi_AC ----------------------
    if samples is None:
        samples = one_step_samples(setup, params, DELTA_FRAC, settings.trials, gen)
    eA, eC, delta = samples["eA"], samples["eC"], samples["delta"]
    proj = eC @ delta / float(delta @ delta)
    m, se = mean_se(-proj)
    checks.append(
        check_close(
            "Prop2",
            "noisy drive: alpha_sim(noise) - alpha_sim(noise-free)",
            0.0,
            m - a_sim,
            se,
            note="Bias_C = -alpha Delta + o(n^-1/2): the fluctuation adds no bias",
        )
    )
    mo = moments(eA, eC)
    B = settings.bootstrap

    def _m(key: str):
        return lambda a, c: moments(a, c)[key]

    se_sC = bootstrap_se(_m("s_C"), (eA, eC), B, rng)
    se_k = bootstrap_se(_m("kappa"), (eA, eC), B, rng)
    se_chi = bootstrap_se(_m("chi"), (eA, eC), B, rng)
    se_sAC = bootstrap_se(_m("s_AC"), (eA, eC), B, rng)
    eps = ann.next_order(setup)

    def leading_order(name: str, key: str, sim: float, se: float, order: int, note: str):
        """The row of constant ``key`` to leading order in n: the relative o(1/n) remainder is of the size
        of ann.next_order (the same Hessian-to-curvature ratio enters the CANN's linearisation through
        f*), ``order`` 2 for variances, 1 for their ratios; the derived row adds the propagated
        driven-amplitude spread."""
        return check_close(
            "Prop2",
            name,
            pc[key],
            sim,
            se,
            model_tol=order * eps * pc[key],
            theory_derived=dd[key],
            model_tol_derived=order * eps * dd[key] + sp(key),
            note=note,
        )

    checks.append(
        leading_order("s_C = tr Sigma_C (rad^2)", "s_C", mo["s_C"], se_sC, 2, "Eq. sigma_C_2d_main")
    )
    checks.append(
        leading_order(
            "kappa-bar = sqrt(s_C / s_A)", "kappa_bar", mo["kappa"], se_k, 1, "Eq. variance_ratio_main"
        )
    )
    checks.append(
        check_bool(
            "Prop2",
            "a^2 < rho^2 (rho^2 - xi^2) / xi^2  =>  kappa-bar < 1",
            (params.a**2 < pc["a2_bound"]) and (mo["kappa"] + 3 * se_k < 1.0),
            mo["kappa"],
            note=f"a^2 = {params.a**2:.3g} < bound {pc['a2_bound']:.3g}; sim = measured kappa-bar",
            ok_derived=(dd["kappa_bar"] < 1.0) and (mo["kappa"] + 3 * se_k < 1.0),
        )
    )
    checks.append(
        leading_order("chi_AC = s_AC / sqrt(s_A s_C)", "chi_AC", mo["chi"], se_chi, 1, "Eq. sac_chi_appendix")
    )
    checks.append(leading_order("s_AC (rad^2)", "s_AC", mo["s_AC"], se_sAC, 2, "Eq. sac_appendix"))

    series: dict = {"alpha_paper": pc["alpha"], "alpha_derived": dd["alpha"]}
    # Informational sweeps: alpha vs |Delta| / a, kappa-bar vs a (the a of the main run reuses its samples).
    fracs = [0.02, 0.05, 0.1, 0.2, 0.4, 0.7, 1.0, 1.5, 2.0] if settings.sweeps else [0.5, 2.0]
    series["delta_frac"] = fracs
    series["alpha_vs_delta"] = [residual_fraction(params, setup, f) for f in fracs]
    a_vals = [0.25, 0.3, 0.4, 0.5, 0.6, 0.8] if settings.sweeps else [params.a]
    k_sim, k_se, k_th, k_dr = [], [], [], []
    for a in a_vals:
        pa = params.with_(a=a)
        sm = samples if a == params.a else one_step_samples(setup, pa, DELTA_FRAC, settings.sweep_trials, gen)
        mo_a = moments(sm["eA"], sm["eC"])
        k_sim.append(mo_a["kappa"])
        k_se.append(se_k if a == params.a else bootstrap_se(_m("kappa"), (sm["eA"], sm["eC"]), 100, rng))
        k_th.append(paper_constants(setup, pa)["kappa_bar"])
        k_dr.append(derived_driven(setup, pa)[0]["kappa_bar"])
    series.update(
        {"a": a_vals, "kappa_sim": k_sim, "kappa_se": k_se, "kappa_paper": k_th, "kappa_derived": k_dr}
    )
    series["a_bound"] = math.sqrt(pc["a2_bound"])
    if settings.sweeps:
        for a, ks, kse, kt, kd in zip(a_vals, k_sim, k_se, k_th, k_dr, strict=True):
            checks.append(
                check_close(
                    "Prop2",
                    f"sweep a={a:g}: kappa-bar",
                    kt,
                    ks,
                    kse,
                    theory_derived=kd,
                    gating=False,
                    note="informational",
                )
            )
    for f, al in zip(fracs, series["alpha_vs_delta"], strict=True):
        checks.append(
            check_close(
                "Prop2",
                f"sweep |Delta|={f:g}a: alpha",
                pc["alpha"],
                al,
                0.0,
                theory_derived=dd["alpha"],
                gating=False,
                note="informational: leading order in |Delta| / a",
            )
        )
    return Result(
        "prop2",
        "Proposition 2: CANN finite-response bias and covariance",
        checks,
        series=series,
        params={
            "M": setup.M,
            "rho": setup.rho,
            "xi": setup.xi,
            "s": setup.s,
            "delta_over_a": DELTA_FRAC,
            "trials": len(eA),
            "paper": pc,
            "derived_U0": dc,
            "derived": dd,
            "beta_weak": {"sim": beta_w, "paper": bw_p, "derived": bw_d},
        },
    ), samples


def plot(res: Result, axes) -> None:
    s = res.series
    ax = axes[0]
    ax.plot(s["delta_frac"], s["alpha_vs_delta"], "o-", label="sim (noise-free)")
    ax.axhline(s["alpha_paper"], color="C1", ls="--", label=r"paper $e^{-\beta T}$")
    ax.axhline(s["alpha_derived"], color="C2", ls=":", label="re-derived (left null vector)")
    ax.set_xlabel(r"$\|\Delta\| / a$")
    ax.set_ylabel(r"residual fraction $\alpha$")
    ax.set_title("Prop. 2: finite-response bias")
    ax.legend(fontsize=7)
    ax = axes[1]
    ax.errorbar(s["a"], s["kappa_sim"], yerr=[3 * v for v in s["kappa_se"]], fmt="o", label="sim (3 SE)")
    ax.plot(s["a"], s["kappa_paper"], "--", label="paper Eq. variance_ratio")
    ax.plot(s["a"], s["kappa_derived"], ":", label="re-derived")
    ax.axvline(s["a_bound"], color="k", lw=0.8, label="sufficient bound on a")
    ax.set_xlabel("a (rad)")
    ax.set_ylabel(r"$\bar\kappa$")
    ax.set_title("Prop. 2: variance ratio")
    ax.legend(fontsize=7)
