"""The CANN branch: a 2D continuous attractor neural network on an N x N torus.

Paper, Preliminaries: the discrete toroidal implementation (Eq. CANN-discrete-update)

    tau_c (U(t+dt) - U(t)) / dt = -U + I_ext + J (*) r,     r = U o U / (1 + k ||U||_F^2),
    J(p, p') = A / (2 pi a^2) exp(-dis(p, p')^2 / (2 a^2)),

with the conventions of docs/architecture.md: grid coordinates x_i = i 2 pi / N (radians, no end point),
toroidal distance per axis, the recurrent term is the plain discrete circular convolution (a sum over
cells), and one video frame is L Euler steps with the drive held fixed. The recurrent term is computed
exactly by FFT (paper Eq. fft_cann) with the kernel's spectrum precomputed once; a dense circular
convolution and a truncated K x K convolution are kept as references and for the benchmark.

All states carry a batch dimension: U, I_ext and r are B x N x N tensors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.fft
import torch
import torch.nn.functional as F

from htnn.validation import check_choice, check_integer, check_number

#: States may be torch tensors (batched, benchmarks, theory) or NumPy arrays (the tracker's batch-1 path).
Array = torch.Tensor | np.ndarray

__all__ = [
    "CANNParams",
    "CANN",
    "bump_amplitude",
    "critical_inhibition",
    "toroidal_distance",
    "kernel_matrix",
    "circular_conv_fft",
    "circular_conv_direct",
    "circular_conv_truncated",
    "circular_conv_bruteforce",
    "shift_state",
    "recentre_on_peak",
    "decode_argmax",
    "decode_centroid",
]


@dataclass(frozen=True)
class CANNParams:
    """Parameters of the CANN branch, defaults from the paper's implementation details.

    Attributes:
        n: N, cells per side of the toroidal grid (85 = 17 SiamFC response cells x response_up 5).
        steps: L, Euler steps per video frame with the drive held fixed (response time T = L dt).
        dt: Delta t, the Euler time step.
        tau: tau_c, the time constant.
        A: A, the amplitude of the Gaussian recurrent kernel J.
        k: k, the strength of the global divisive inhibition.
        a: a, the kernel width in radians of the torus (0.40 rad is about 5.4 cells at N = 85).
        recentre: how the state is carried to the next frame's grid: ``"peak"`` shifts U so the
            CANN's own peak sits at the grid centre; ``"estimate"`` shifts by the decoded estimate's
            displacement so the bump keeps its image position; ``"none"`` never shifts.
    """

    n: int = 85
    steps: int = 8
    dt: float = 1.0
    tau: float = 0.71
    A: float = 2.01
    k: float = 0.08
    a: float = 0.40
    recentre: str = "peak"

    def __post_init__(self) -> None:
        check_integer("CANN", "n (N)", self.n, 3, 4096)
        check_integer("CANN", "steps (L)", self.steps, 0, 10_000)
        for name in ("dt", "tau", "A", "a"):
            check_number("CANN", name, getattr(self, name), 0.0, low_open=True)
        check_number("CANN", "k", self.k, 0.0)
        check_choice("CANN", "recentre", self.recentre, ("peak", "estimate", "none"))

    def with_(self, **changes: object) -> CANNParams:
        return replace(self, **changes)

    @property
    def centre(self) -> int:
        """Index of the grid centre cell (42 for N = 85): the search-region centre."""
        return self.n // 2

    @property
    def cell_rad(self) -> float:
        """Size of one cell in radians of the torus."""
        return 2.0 * math.pi / self.n

    @property
    def a_cells(self) -> float:
        """The kernel width a expressed in grid cells."""
        return self.a / self.cell_rad


def critical_inhibition(params: CANNParams) -> float:
    """k_c = rho A^2 / (32 pi a^2) with rho = N^2 / (2 pi)^2: bumps exist for k < k_c."""
    rho = params.n**2 / (2.0 * math.pi) ** 2
    return rho * params.A**2 / (32.0 * math.pi * params.a**2)


def bump_amplitude(params: CANNParams) -> float:
    """U0 = (1 + sqrt(1 - k / k_c)) A / (8 pi a^2 k), the stationary bump's peak."""
    k_c = critical_inhibition(params)
    if params.k >= k_c:
        raise ValueError(f"k = {params.k} >= k_c = {k_c:.4g}: no stationary bump exists")
    if params.k == 0:
        raise ValueError("k = 0: without inhibition the bump amplitude is unbounded")
    return (1.0 + math.sqrt(1.0 - params.k / k_c)) * params.A / (8.0 * math.pi * params.a**2 * params.k)


def toroidal_distance(n: int, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """Per-axis toroidal distance (radians) of index offset d = 0..n-1 from index 0: min(d, n - d) 2pi/n."""
    d = torch.arange(n, dtype=dtype)
    return torch.minimum(d, n - d) * (2.0 * math.pi / n)


def kernel_matrix(params: CANNParams, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """The recurrent kernel J on the N x N grid, centred at index (0, 0) (periodic layout)."""
    d = toroidal_distance(params.n, torch.float64)
    dis2 = d[:, None] ** 2 + d[None, :] ** 2
    J = params.A / (2.0 * math.pi * params.a**2) * torch.exp(-dis2 / (2.0 * params.a**2))
    return J.to(dtype)


def circular_conv_fft(r: torch.Tensor, kernel_hat: torch.Tensor) -> torch.Tensor:
    """J (*) r by FFT, with ``kernel_hat = rfft2(J)`` precomputed; r is (..., N, N)."""
    n0, n1 = r.shape[-2:]
    return torch.fft.irfft2(torch.fft.rfft2(r) * kernel_hat, s=(n0, n1))


def _centred_kernel(J: torch.Tensor, size: int) -> torch.Tensor:
    """Crop the periodic kernel J (centred at index 0) to a size x size window centred at its middle.

    Offsets run from -(size // 2) to size - 1 - size // 2, so an even full-size window still covers every
    offset of the torus exactly once.
    """
    n = J.shape[-1]
    offsets = torch.arange(size) - size // 2
    idx = offsets % n
    return J[idx][:, idx]


def _conv_with_window(r: torch.Tensor, window: torch.Tensor) -> torch.Tensor:
    """Circular convolution of r (B x N x N) with a centred window (K x K) by one conv2d pass."""
    size = window.shape[-1]
    lo = size // 2
    hi = size - 1 - lo
    x = r.unsqueeze(1)
    x = F.pad(x, (lo, hi, lo, hi), mode="circular") if size > 1 else x
    # conv2d is a correlation: flip the window so this is a true convolution (J is symmetric on the torus
    # anyway, but an even window is not symmetric about its middle).
    w = torch.flip(window, dims=(0, 1)).to(r.dtype)[None, None]
    out = F.conv2d(x, w)
    return out.squeeze(1)


def circular_conv_direct(r: torch.Tensor, J: torch.Tensor) -> torch.Tensor:
    """The exact circular convolution as a dense O(N^4) sum over every kernel offset (one conv2d)."""
    n = J.shape[-1]
    window = _centred_kernel(J, n)
    if n % 2 == 0:
        # Even N: offsets -N/2..N/2-1 flipped become -N/2+1..N/2; pad so output index i sums r[i - o].
        x = F.pad(r.unsqueeze(1), (n // 2 - 1, n // 2, n // 2 - 1, n // 2), mode="circular")
        w = torch.flip(window, dims=(0, 1)).to(r.dtype)[None, None]
        return F.conv2d(x, w).squeeze(1)
    return _conv_with_window(r, window)


def circular_conv_truncated(r: torch.Tensor, J: torch.Tensor, size: int) -> torch.Tensor:
    """Truncated convolution: only the K x K kernel offsets nearest 0 (K rounded up to odd)."""
    size = int(size)
    if size < 1:
        raise ValueError(f"truncated kernel size K must be >= 1, got {size}")
    if size % 2 == 0:
        size += 1
    size = min(size, J.shape[-1] if J.shape[-1] % 2 == 1 else J.shape[-1] - 1)
    return _conv_with_window(r, _centred_kernel(J, size))


def circular_conv_bruteforce(r: torch.Tensor, J: torch.Tensor) -> torch.Tensor:
    """Reference by definition: out[b, i, j] = sum_{p, q} J[(i - p) % N, (j - q) % N] r[b, p, q].

    Builds the N^2 x N^2 circulant matrix explicitly: only for small N (tests).
    """
    n = J.shape[-1]
    i = torch.arange(n)
    di = (i[:, None] - i[None, :]) % n  # (i, p) -> (i - p) mod n
    W = J[di[:, None, :, None], di[None, :, None, :]]  # (i, j, p, q)
    return torch.einsum("ijpq,bpq->bij", W.to(r.dtype), r)


def shift_state(U: torch.Tensor, di: torch.Tensor | int, dj: torch.Tensor | int) -> torch.Tensor:
    """Circularly move the content of U by (di, dj) cells: out[i, j] = U[i - di, j - dj].

    di, dj are ints or per-batch integer tensors of shape (B,).
    """
    if isinstance(di, int) and isinstance(dj, int):
        return torch.roll(U, shifts=(di, dj), dims=(-2, -1))
    di_t = torch.as_tensor(di).reshape(-1)
    dj_t = torch.as_tensor(dj).reshape(-1)
    out = torch.empty_like(U)
    for b in range(U.shape[0]):
        out[b] = torch.roll(U[b], shifts=(int(di_t[b]), int(dj_t[b])), dims=(-2, -1))
    return out


def decode_argmax(S: torch.Tensor) -> torch.Tensor:
    """Integer (row, col) of each map's maximum: B x 2 long tensor (first maximum in raster order)."""
    b, n0, n1 = S.shape
    flat = S.reshape(b, -1).argmax(dim=1)
    return torch.stack((flat // n1, flat % n1), dim=1)


def decode_centroid(
    S: torch.Tensor, radius: float | None = None, around: torch.Tensor | None = None, iterations: int = 5
) -> torch.Tensor:
    """Sub-cell toroidal centroid of each map's main hump: B x 2 float tensor (row, col).

    Starting from the reference cell (the argmax, or ``around``: B x 2 cells), offsets are wrapped onto
    [-N/2, N/2) so the centroid is periodic, and the weighted mean of the map's positive part within
    ``radius`` cells is taken. With a radius the window is re-centred on the estimate (mean shift) so a
    window that starts on the integer argmax does not bias the sub-cell result toward it.
    """
    b, n0, n1 = S.shape
    start = decode_argmax(S) if around is None else torch.as_tensor(around).reshape(b, 2)
    centre = start.to(S.dtype).clone()
    rows = torch.arange(n0, dtype=S.dtype)
    cols = torch.arange(n1, dtype=S.dtype)
    w0 = S.clamp(min=0)
    for _ in range(max(1, iterations) if radius is not None else 1):
        dr = (rows[None, :] - centre[:, :1] + n0 / 2) % n0 - n0 / 2  # B x n0
        dc = (cols[None, :] - centre[:, 1:] + n1 / 2) % n1 - n1 / 2  # B x n1
        w = w0
        if radius is not None:
            w = w0 * (dr[:, :, None] ** 2 + dc[:, None, :] ** 2 <= radius**2)
        total = w.sum(dim=(1, 2)).clamp(min=torch.finfo(S.dtype).tiny)
        mr = (w * dr[:, :, None]).sum(dim=(1, 2)) / total
        mc = (w * dc[:, None, :]).sum(dim=(1, 2)) / total
        centre = centre + torch.stack((mr, mc), dim=1)
    return torch.stack((centre[:, 0] % n0, centre[:, 1] % n1), dim=1)


def recentre_on_peak(U: torch.Tensor, centre: int | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Shift each state so its peak sits at the grid centre (mode ``"peak"``).

    Returns the shifted state and the per-batch (di, dj) shift applied (B x 2).
    """
    n = U.shape[-1]
    c = n // 2 if centre is None else centre
    peak = decode_argmax(U)
    shift = c - peak
    return shift_state(U, shift[:, 0], shift[:, 1]), shift


class CANN:
    """The CANN dynamics with an exactly FFT-computed recurrent term.

    The kernel spectrum F(J) is computed once at construction (paper: "F(J) is precomputed and reused").
    """

    def __init__(
        self,
        params: CANNParams | None = None,
        dtype: torch.dtype = torch.float32,
        device: torch.device | str = "cpu",
    ) -> None:
        self.params = params or CANNParams()
        self.dtype = dtype
        self.device = torch.device(device)
        self.kernel = kernel_matrix(self.params, torch.float64).to(self.device)
        # Spectrum computed in float64 then cast, so float32 runs carry no extra kernel error.
        self.kernel_hat = torch.fft.rfft2(self.kernel).to(
            torch.complex64 if dtype == torch.float32 else torch.complex128
        )
        self.kernel = self.kernel.to(dtype)
        self.kernel_hat_np = scipy.fft.rfft2(kernel_matrix(self.params, torch.float64).numpy())
        self.kernel_hat_np32 = self.kernel_hat_np.astype(np.complex64)

    # --- the update, piece by piece -------------------------------------------------------------
    def rate(self, U: Array) -> Array:
        """r = U o U / (1 + k ||U||_F^2), the norm taken per batch element."""
        U2 = U * U
        if isinstance(U2, np.ndarray):
            norm = U2.sum(axis=(-2, -1), keepdims=True)
        else:
            norm = U2.sum(dim=(-2, -1), keepdim=True)
        return U2 / (1.0 + self.params.k * norm)

    def recurrent(self, r: Array) -> Array:
        """J (*) r, exact by FFT.

        NumPy states go through scipy's single-threaded FFT: the tracker's batch-1 85 x 85 transforms are
        too small to gain from threads, and torch's intra-op threads would contend with the network's.
        """
        if isinstance(r, np.ndarray):
            hat = self.kernel_hat_np if r.dtype == np.float64 else self.kernel_hat_np32
            out = scipy.fft.irfft2(scipy.fft.rfft2(r, workers=1) * hat, s=r.shape[-2:], workers=1)
            return out.astype(r.dtype, copy=False)
        return circular_conv_fft(r, self.kernel_hat)

    def step(self, U: Array, drive: Array | float = 0.0) -> Array:
        """One Euler step: U + dt / tau_c (-U + I_ext + J (*) r)."""
        p = self.params
        return U + (p.dt / p.tau) * (-U + drive + self.recurrent(self.rate(U)))

    def run(self, U: Array, drive: Array | float = 0.0, steps: int | None = None) -> Array:
        """Hold the drive fixed for ``steps`` (default L) Euler steps: one video frame."""
        n_steps = self.params.steps if steps is None else steps
        for _ in range(n_steps):
            U = self.step(U, drive)
        return U

    # --- states -----------------------------------------------------------------------------------
    @property
    def amplitude(self) -> float:
        """U0 of the stationary bump."""
        return bump_amplitude(self.params)

    def bump(self, batch: int = 1, centre: tuple[float, float] | None = None) -> torch.Tensor:
        """The stationary bump U0 exp(-d^2 / (4 a^2)) centred at ``centre`` (cells; default grid centre)."""
        p = self.params
        c0, c1 = (p.centre, p.centre) if centre is None else centre
        idx = torch.arange(p.n, dtype=torch.float64)

        def axis_dist(c: float) -> torch.Tensor:
            d = torch.remainder(idx - c, p.n)
            return torch.minimum(d, p.n - d) * p.cell_rad

        d2 = axis_dist(c0)[:, None] ** 2 + axis_dist(c1)[None, :] ** 2
        U = self.amplitude * torch.exp(-d2 / (4.0 * p.a**2))
        return U.to(device=self.device, dtype=self.dtype).expand(batch, p.n, p.n).clone()

    def carry(self, U: Array, estimate_shift: torch.Tensor | np.ndarray | None = None) -> Array:
        """Carry the state to the next frame's grid (the search region is recentred on each estimate).

        ``estimate_shift`` is the decoded estimate's offset from the grid centre (B x 2 cells), needed by
        the ``"estimate"`` mode: the grid moves by that offset so the content moves by its negative.
        """
        mode = self.params.recentre
        if isinstance(U, np.ndarray) and mode == "peak":  # the tracker's path: a pure permutation
            out = np.empty_like(U)
            c = self.params.centre
            for b in range(U.shape[0]):
                i, j = divmod(int(np.argmax(U[b])), U.shape[-1])  # the first maximum, as torch's argmax
                out[b] = np.roll(U[b], (c - i, c - j), axis=(-2, -1))
            return out
        if isinstance(U, np.ndarray):
            return self.carry(torch.from_numpy(U), estimate_shift).numpy()
        if mode == "peak":
            return recentre_on_peak(U, self.params.centre)[0]
        if mode == "estimate":
            if estimate_shift is None:
                raise ValueError("recentre='estimate' needs the estimate's displacement")
            s = torch.as_tensor(estimate_shift).round().long().reshape(-1, 2)
            return shift_state(U, -s[:, 0], -s[:, 1])
        return U
