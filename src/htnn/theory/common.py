"""Shared machinery for the Monte-Carlo checks of the paper's theory.

Units: every length is in radians of the CANN torus (x_i = i 2 pi / N, no end point), so the paper's
a, rho, xi, omega_s, Delta and r_s are directly comparable with ``CANNParams.a``. Time is in units of the
CANN's own time axis (one Euler step lasts ``dt``; one frame lasts T = L dt).

Contents: synthetic response maps (the Bayes response f* of App. ``app:bayes_response`` plus a stationary
Gaussian field with the covariance of Assumption ``assump:local_covariance``), a sub-cell local maximiser
(the paper's ANN estimator, Prop. ``prop:ann_unbiased_2d_main``), a bump-centre decoder for the CANN,
the paper's closed-form constants, the constants re-derived for our discrete CANN, and the ``Check``
record every result module returns.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from htnn.cann import CANN, CANNParams

DTYPE = torch.float64


# --------------------------------------------------------------------------------------------------
# Check records
# --------------------------------------------------------------------------------------------------
BASES = ("derived", "paper")


@dataclass
class Check:
    """One theory-vs-simulation comparison, evaluated against BOTH sets of closed-form constants.

    ``theory_paper`` / ``theory_derived`` are the predictions from the paper's constants and from the
    constants re-derived for our CANN (``derived_constants``); ``tol_*`` the accepted |sim - theory| for
    each, max(z SE, modelling tolerance); ``passed_*`` the verdicts. ``basis`` picks the set that gates
    (``theory``, ``tol`` and ``passed`` read it). ``ci`` is the simulated value's z-sigma interval;
    ``gating`` False marks informational rows that never fail the run. Rows whose prediction does not
    involve the contested constants carry the same value on both sides.
    """

    result: str
    name: str
    theory_paper: float
    theory_derived: float
    sim: float
    se: float
    tol_paper: float
    tol_derived: float
    passed_paper: bool
    passed_derived: bool
    z: float = 3.0
    gating: bool = True
    note: str = ""
    extra: dict = field(default_factory=dict)
    basis: str = "derived"

    def _pick(self, what: str):
        if self.basis not in BASES:
            raise ValueError(f"unknown constants {self.basis!r} (derived | paper)")
        return getattr(self, f"{what}_{self.basis}")

    @property
    def theory(self) -> float:
        return self._pick("theory")

    @property
    def tol(self) -> float:
        return self._pick("tol")

    @property
    def passed(self) -> bool:
        return self._pick("passed")

    @property
    def ci(self) -> tuple[float, float]:
        return (self.sim - self.z * self.se, self.sim + self.z * self.se)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["theory"], d["tol"], d["passed"] = self.theory, self.tol, self.passed
        d["ci_lo"], d["ci_hi"] = self.ci
        return d


def check_close(
    result: str,
    name: str,
    theory: float,
    sim: float,
    se: float,
    model_tol: float = 0.0,
    z: float = 3.0,
    gating: bool = True,
    note: str = "",
    theory_derived: float | None = None,
    model_tol_derived: float | None = None,
    **extra: object,
) -> Check:
    """|sim - theory| <= max(z SE, model_tol): the Monte-Carlo error or the leading-order remainder.

    ``theory`` / ``model_tol`` are the paper's; ``theory_derived`` / ``model_tol_derived`` default to them
    (rows that do not depend on the contested constants)."""
    td = theory if theory_derived is None else theory_derived
    mtd = model_tol if model_tol_derived is None else model_tol_derived
    tol_p, tol_d = max(z * se, model_tol), max(z * se, mtd)
    fin = bool(np.isfinite(sim))
    return Check(
        result,
        name,
        float(theory),
        float(td),
        float(sim),
        float(se),
        float(tol_p),
        float(tol_d),
        fin and abs(sim - theory) <= tol_p,
        fin and abs(sim - td) <= tol_d,
        z,
        gating,
        note,
        dict(extra),
    )


def check_bool(
    result: str,
    name: str,
    ok: bool,
    sim: float,
    note: str = "",
    gating: bool = True,
    ok_derived: bool | None = None,
) -> Check:
    """A qualitative statement (an inequality); theory 1 = holds, sim = the measured margin.
    ``ok`` is the verdict with the paper's constants, ``ok_derived`` (default: the same) with ours."""
    okd = ok if ok_derived is None else ok_derived
    return Check(result, name, 1.0, 1.0, float(sim), 0.0, 0.0, 0.0, bool(ok), bool(okd), 0.0, gating, note)


def spread(fn, centre: dict, lo: dict, hi: dict) -> float:
    """max |fn(lo) - fn(centre)|, |fn(hi) - fn(centre)|: a modelling uncertainty propagated through fn."""
    c = fn(centre)
    return max(abs(fn(lo) - c), abs(fn(hi) - c))


# --------------------------------------------------------------------------------------------------
# Grid, response maps and Gaussian fields
# --------------------------------------------------------------------------------------------------
def axis_offset(n: int, centre: torch.Tensor) -> torch.Tensor:
    """Wrapped signed offset (radians) of every grid index from per-batch centres (B, radians): B x n."""
    h = 2.0 * math.pi / n
    x = torch.arange(n, dtype=DTYPE) * h
    d = x[None, :] - centre[:, None]
    return torch.remainder(d + math.pi, 2.0 * math.pi) - math.pi


def gaussian_map(n: int, centre: torch.Tensor, width: float, amp: float | torch.Tensor = 1.0) -> torch.Tensor:
    """amp exp(-dis(x, c)^2 / (2 width^2)) on the torus for per-batch centres c (B x 2 radians): B x n x n.

    Separable in the two axes (toroidal distance per axis).
    """
    g0 = torch.exp(-(axis_offset(n, centre[:, 0]) ** 2) / (2.0 * width**2))
    g1 = torch.exp(-(axis_offset(n, centre[:, 1]) ** 2) / (2.0 * width**2))
    out = g0[:, :, None] * g1[:, None, :]
    amp_t = torch.as_tensor(amp, dtype=DTYPE)
    return out * (amp_t.reshape(-1, 1, 1) if amp_t.ndim else amp_t)


class GaussianField:
    """Stationary zero-mean Gaussian field on the N x N torus with K(u, v) = s^2 exp(-|u - v|^2 / (2 xi^2)).

    Assumption ``assump:local_covariance`` with s = sigma_G / sqrt(n). Sampled exactly by FFT: the
    periodised covariance is circulant, its spectrum is non-negative, and white noise filtered by the
    square root of that spectrum has exactly this covariance on the grid.
    """

    def __init__(self, n: int, xi: float, std: float) -> None:
        self.n, self.xi, self.std = n, xi, std
        h = 2.0 * math.pi / n
        d = torch.arange(n, dtype=DTYPE)
        d = torch.minimum(d, n - d) * h
        cov = std**2 * torch.exp(-(d[:, None] ** 2 + d[None, :] ** 2) / (2.0 * xi**2))
        spec = torch.fft.rfft2(cov).real.clamp(min=0.0)
        self.filt = torch.sqrt(spec)

    def sample(self, batch: int, gen: torch.Generator) -> torch.Tensor:
        w = torch.randn(batch, self.n, self.n, generator=gen, dtype=DTYPE)
        return torch.fft.irfft2(torch.fft.rfft2(w) * self.filt, s=(self.n, self.n))


def fourier_maximiser(S: torch.Tensor, start: torch.Tensor, iters: int = 5) -> torch.Tensor:
    """Continuous local maximiser of each map near ``start`` (B x 2 radians), by Newton on the exact
    trigonometric (Fourier) interpolant of the grid samples.

    This is the paper's ANN estimator (Prop. ``prop:ann_unbiased_2d_main``: the local maximiser of
    S_A^(n) around u = 0), free of the cell quantisation of a plain argmax. The maps here are band-limited
    to well within the grid's Nyquist rate (widths of several cells), so the interpolant is the field.
    """
    b, n, _ = S.shape
    h = 2.0 * math.pi / n
    F = torch.fft.fft2(S) / (n * n)
    k = torch.fft.fftfreq(n, d=1.0 / n).to(DTYPE)  # signed integer wavenumbers (per radian)
    ik = 1j * k
    p = start.clone().to(DTYPE)
    for _ in range(iters):
        e0 = torch.exp(1j * k[None, :] * p[:, :1])  # B x n
        e1 = torch.exp(1j * k[None, :] * p[:, 1:])
        d0 = [e0, e0 * ik, e0 * ik * ik]
        d1 = [e1, e1 * ik, e1 * ik * ik]

        def ev(i: int, j: int, d0: list = d0, d1: list = d1) -> torch.Tensor:
            return torch.einsum("bk,bkl,bl->b", d0[i], F, d1[j]).real

        g = torch.stack((ev(1, 0), ev(0, 1)), dim=1)
        h00, h01, h11 = ev(2, 0), ev(1, 1), ev(0, 2)
        det = h00 * h11 - h01 * h01
        step0 = (h11 * g[:, 0] - h01 * g[:, 1]) / det
        step1 = (-h01 * g[:, 0] + h00 * g[:, 1]) / det
        step = torch.stack((step0, step1), dim=1)
        # keep each Newton step within one cell (the start is the grid argmax, within half a cell)
        step = step.clamp(-h, h)
        p = p - step
    return p


def grid_argmax_rad(S: torch.Tensor) -> torch.Tensor:
    """Integer argmax of each map in radians (B x 2)."""
    b, n, _ = S.shape
    flat = S.reshape(b, -1).argmax(dim=1)
    return torch.stack((flat // n, flat % n), dim=1).to(DTYPE) * (2.0 * math.pi / n)


def wrap(d: torch.Tensor) -> torch.Tensor:
    """Wrap angles (radians) onto [-pi, pi)."""
    return torch.remainder(d + math.pi, 2.0 * math.pi) - math.pi


def bump_centre(U: torch.Tensor, power: float = 3.0) -> torch.Tensor:
    """The CANN bump centre (B x 2 radians): the toroidal (circular-mean) centroid of relu(U)^power.

    Why this decoder: with the bump U = U~(x - z) + R_perp (App. ``app:proof_cann_bv_2d``), the first-order
    change of the centroid of U~^p under a perturbation R is proportional to <u_i U~^(p-1), R>. For our rate
    r = U^2 / (1 + k ||U||^2) the left null vectors of the linearised dynamics (the functionals that see
    only the translational coordinate z and none of the decaying deformation modes) are u_i U~^2
    (see ``derived_constants``), so p = 3 reads exactly the translational coordinate to first order.
    The circular mean per axis is periodic and sub-cell exact for a symmetric bump (aliasing of a
    7.6-cell-wide bump on an 85-cell torus is below 1e-12), and cubing makes the far-field response to
    the noisy drive (|U| ~ 1e-2 against U0 ~ 12) invisible. ``decode_centroid`` of htnn.cann (a disk
    around the integer argmax) is sub-cell biased by its truncation, which is why it is not used here.
    """
    n = U.shape[-1]
    w = U.clamp(min=0) ** power
    x = torch.arange(n, dtype=DTYPE) * (2.0 * math.pi / n)
    e = torch.exp(1j * x)
    m0 = torch.einsum("bij,i->b", w.to(torch.complex128), e)
    m1 = torch.einsum("bij,j->b", w.to(torch.complex128), e)
    return torch.stack((torch.angle(m0), torch.angle(m1)), dim=1) % (2.0 * math.pi)


def make_cann(params: CANNParams | None = None) -> CANN:
    return CANN(params or CANNParams(), dtype=DTYPE)


def bump_at(cann: CANN, centre: torch.Tensor) -> torch.Tensor:
    """Stationary bumps U0 exp(-d^2 / (4 a^2)) at per-batch centres (B x 2 radians)."""
    p = cann.params
    return gaussian_map(p.n, centre, math.sqrt(2.0) * p.a, cann.amplitude)


# --------------------------------------------------------------------------------------------------
# Closed-form constants
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Setup:
    """The one-step response model (Sec. ``subsec:bias_variance_complementarity``): f* = M exp(-u^2/2rho^2),
    delta_n with K = s^2 exp(-|u - v|^2 / 2 xi^2), s = sigma_G / sqrt(n) (only s enters)."""

    M: float = 1.0
    rho: float = 0.40
    xi: float = 0.20
    s: float = 0.01


def paper_constants(setup: Setup, params: CANNParams) -> dict[str, float]:
    """The paper's constants, straight from its equations, with U0 from the CANN parameters (the stationary
    bump).

    beta, gamma_dyn: Sec. ``subsec:bias_variance_complementarity`` / App. ``app:proof_cann_bv_2d``;
    alpha = exp(-beta T), T = L dt; s_A: Eq. ``eq:sigma_A_2d_main``; s_C: Eq. ``eq:sigma_C_2d_main``;
    kappa-bar: Eq. ``eq:variance_ratio_main``; chi_AC, s_AC: Eq. ``eq:sac_chi_appendix``.
    """
    M, rho, xi, s = setup.M, setup.rho, setup.xi, setup.s
    a, tau = params.a, params.tau
    U0 = CANN(params, dtype=DTYPE).amplitude
    T = params.steps * params.dt
    r2, x2, a2 = rho**2, xi**2, a**2
    beta = 8.0 * M * a2 * r2 / (tau * U0 * (r2 + 2 * a2) ** 2)
    gamma = math.sqrt(2.0 / math.pi) / (tau * U0)
    alpha = math.exp(-beta * T)
    s_A = 2 * s**2 * r2**2 / (M**2 * x2)
    s_C = 2 * s**2 * (1 - alpha) ** 2 * x2 * (r2 + 2 * a2) ** 4 / (M**2 * r2**2 * (x2 + 4 * a2) ** 2)
    kappa = (1 - alpha) * x2 * (r2 + 2 * a2) ** 2 / (r2**2 * (x2 + 4 * a2))
    chi = x2 * (x2 + 4 * a2) / (x2 + 2 * a2) ** 2
    s_AC = 2 * s**2 * (1 - alpha) * x2 * (r2 + 2 * a2) ** 2 / (M**2 * (x2 + 2 * a2) ** 2)
    return {
        "U0": U0,
        "T": T,
        "beta": beta,
        "gamma_dyn": gamma,
        "alpha": alpha,
        "s_A": s_A,
        "s_C": s_C,
        "s_AC": s_AC,
        "kappa_bar": kappa,
        "chi_AC": chi,
        "a2_bound": r2 * (r2 - x2) / x2,  # Eq. eq:variance_ratio_bound_main
        "a2_lower": (r2 - x2) / 2,  # Eq. eq:a_design
    }


def derived_constants(setup: Setup, params: CANNParams, U0: float | None = None) -> dict[str, float]:
    """The same constants re-derived for OUR discrete CANN (the default gating set of ``htnn theory``).

    The paper projects the drive onto the normalised translational modes r_i ~ u_i exp(-u^2 / 4a^2)
    (Assumption ``assump:cann_modal_reduction``), i.e. onto the right null vectors dU~/dz_i of the
    linearised dynamics. The linearisation of Eq. ``equ:CANN-discrete-update`` at the bump,
    L phi = -phi + J (*) (dr/dU phi), is not self-adjoint: on odd perturbations dr/dU acts as 2 U~ / B
    (the divisive term drops out), so the LEFT null vectors are psi_i = U~ dU~/dz_i ~ u_i exp(-u^2 / 2a^2).
    Projecting tau dU/dt = ... + I_ext onto psi_i gives the exact first-order centre velocity

        dz_i/dt = <psi_i, I_ext> / (tau <psi_i, -d_i U~>),   <psi_i, -d_i U~> = 4 pi U0 a^2 / 9,

    (inner products as sums over cells cancel the grid density), hence for f*:
        beta_lin = 9 M a^2 rho^2 / (2 tau U0 (a^2 + rho^2)^2)
    [paper: 8 M a^2 rho^2 / (tau U0 (rho^2 + 2a^2)^2)]
    and for the noise, Var<psi_1, G> = pi^2 s^2 xi^2 a^8 / (a^2 + xi^2/2)^2,
    Cov(d_1 G(0), <psi_1, G>) = 2 pi s^2 a^4 xi^2 / (a^2 + xi^2)^2. The explicit Euler step gives the
    discrete factor alpha_euler = (1 - beta dt)^L in place of exp(-beta T), and (1 - alpha) / beta still
    multiplies the noise term (sum of (1 - beta dt)^k dt over the L steps).

    ``U0`` (default: the undriven stationary bump's amplitude) substitutes the bump amplitude the drive
    actually sustains (``cann_bv.driven_amplitude``): beta scales as 1 / U0, the noise gain (1 - alpha) /
    (beta <psi, -dU~>) only through alpha, chi_AC not at all. ``tests/test_theory.py`` checks beta against the
    numerically linearised update (left / right null vectors of the Jacobian).
    """
    M, rho, xi, s = setup.M, setup.rho, setup.xi, setup.s
    a, tau, dt, L = params.a, params.tau, params.dt, params.steps
    U0 = CANN(params, dtype=DTYPE).amplitude if U0 is None else U0
    r2, x2, a2 = rho**2, xi**2, a**2
    norm = tau * 4.0 * math.pi * U0 * a2 / 9.0  # tau <psi, -dU~>
    beta = 9.0 * M * a2 * r2 / (2.0 * tau * U0 * (a2 + r2) ** 2)
    alpha_c = math.exp(-beta * L * dt)
    alpha_e = (1.0 - beta * dt) ** L
    gain = (1.0 - alpha_e) / beta / norm  # displacement per unit <psi, delta>
    var_psi = math.pi**2 * s**2 * x2 * a**8 / (a2 + x2 / 2) ** 2
    cov_grad_psi = 2.0 * math.pi * s**2 * a**4 * x2 / (a2 + x2) ** 2
    s_A = 2 * s**2 * r2**2 / (M**2 * x2)
    s_C = 2 * gain**2 * var_psi
    s_AC = 2 * (r2 / M) * gain * cov_grad_psi
    return {
        "U0": U0,
        "beta": beta,
        "alpha_cont": alpha_c,
        "alpha": alpha_e,
        "s_A": s_A,
        "s_C": s_C,
        "s_AC": s_AC,
        "kappa_bar": math.sqrt(s_C / s_A),
        "chi_AC": s_AC / math.sqrt(s_A * s_C),
    }


def paper_pull(r: np.ndarray, A_s: float, omega: float, params: CANNParams, U0: float) -> np.ndarray:
    """|dx_C,s/dt| = beta_s r exp(-r^2 / (2 (omega^2 + 2 a^2))), Eq. ``eq:remote_peak_pull``."""
    a2 = params.a**2
    beta_s = 8.0 * A_s * a2 * omega**2 / (params.tau * U0 * (omega**2 + 2 * a2) ** 2)
    return beta_s * r * np.exp(-(r**2) / (2.0 * (omega**2 + 2 * a2)))


def derived_pull(r: np.ndarray, A_s: float, omega: float, params: CANNParams, U0: float) -> np.ndarray:
    """The same pull from the left-null-vector projection (see ``derived_constants``):
    9 A_s a^2 omega^2 / (2 tau U0 (a^2 + omega^2)^2) r exp(-r^2 / (2 (omega^2 + a^2)))."""
    a2 = params.a**2
    b = 9.0 * A_s * a2 * omega**2 / (2.0 * params.tau * U0 * (a2 + omega**2) ** 2)
    return b * r * np.exp(-(r**2) / (2.0 * (omega**2 + a2)))


# --------------------------------------------------------------------------------------------------
# Statistics helpers
# --------------------------------------------------------------------------------------------------
def mean_se(x: np.ndarray) -> tuple[float, float]:
    x = np.asarray(x, dtype=float)
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(len(x)))


def bootstrap_se(fn, arrays: tuple[np.ndarray, ...], reps: int, rng: np.random.Generator) -> float:
    """Standard error of a statistic fn(*arrays) by the non-parametric bootstrap over trials."""
    n = len(arrays[0])
    vals = []
    for _ in range(reps):
        idx = rng.integers(0, n, n)
        vals.append(fn(*(a[idx] for a in arrays)))
    return float(np.std(vals, ddof=1))


# --------------------------------------------------------------------------------------------------
# Settings and results
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Settings:
    """Monte-Carlo sizes: ``fast`` is what CI runs, ``full`` adds trials and the informational sweeps."""

    name: str = "fast"
    trials: int = 300  # one-step Monte-Carlo trials (Props 1-2, Thm 1)
    sweep_trials: int = 100  # per point of the informational noise / a sweeps
    ct_trials: int = 12  # continuous-time trajectories
    ct_steps: int = 200  # Euler steps per trajectory (burn-in included)
    ct_burn: int = 60
    fusion_trials: int = 100  # remote-distractor trials
    bootstrap: int = 200
    sweeps: bool = False  # the a / noise / speed sweeps (informational) in full detail

    @staticmethod
    def get(name: str) -> Settings:
        if name == "fast":
            return Settings()
        if name == "full":
            return Settings(
                name="full",
                trials=2000,
                sweep_trials=300,
                ct_trials=64,
                ct_steps=400,
                ct_burn=100,
                fusion_trials=1000,
                bootstrap=400,
                sweeps=True,
            )
        raise ValueError(f"unknown theory setting {name!r} (fast | full)")


@dataclass
class Result:
    """What a result module returns: its checks, plot series and the parameters it ran with."""

    key: str
    title: str
    checks: list[Check]
    series: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)
