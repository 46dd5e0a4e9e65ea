"""The CANN branch against independent expectations: brute-force sums, the closed-form bump, symmetry."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from htnn.cann import (
    CANN,
    CANNParams,
    bump_amplitude,
    circular_conv_bruteforce,
    circular_conv_direct,
    circular_conv_truncated,
    critical_inhibition,
    decode_argmax,
    decode_centroid,
    kernel_matrix,
    recentre_on_peak,
    shift_state,
)


def _rel(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((a - b).norm() / b.norm())


def _numpy_direct_sum(r: np.ndarray, n: int, A: float, a: float) -> np.ndarray:
    """The circular sum written out from the paper's definition, with its own kernel and distance."""
    out = np.zeros_like(r)
    cell = 2 * np.pi / n
    for i in range(n):
        for j in range(n):
            di = np.abs(i - np.arange(n))
            dj = np.abs(j - np.arange(n))
            di = np.minimum(di, n - di) * cell
            dj = np.minimum(dj, n - dj) * cell
            J = A / (2 * np.pi * a**2) * np.exp(-(di[:, None] ** 2 + dj[None, :] ** 2) / (2 * a**2))
            out[:, i, j] = (J[None] * r).sum(axis=(1, 2))
    return out


@pytest.mark.parametrize("n", [15, 16, 23, 24])
@pytest.mark.parametrize("dtype,tol", [(torch.float32, 1e-5), (torch.float64, 1e-10)])
def test_fft_equals_direct_sum(n: int, dtype: torch.dtype, tol: float) -> None:
    params = CANNParams(n=n)
    cann = CANN(params, dtype=dtype)
    gen = torch.Generator().manual_seed(n)
    r = torch.rand(3, n, n, generator=gen, dtype=torch.float64)
    reference = torch.from_numpy(_numpy_direct_sum(r.numpy(), n, params.A, params.a))
    fft = cann.recurrent(r.to(dtype)).double()
    assert _rel(fft, reference) < tol
    # The benchmark's dense and brute-force references agree with the written-out sum too.
    assert _rel(circular_conv_direct(r, kernel_matrix(params)), reference) < 1e-12
    assert _rel(circular_conv_bruteforce(r, kernel_matrix(params)), reference) < 1e-12


def test_fft_equals_dense_at_paper_size() -> None:
    cann = CANN(CANNParams(), dtype=torch.float32)
    r = torch.rand(4, 85, 85, generator=torch.Generator().manual_seed(0))
    assert _rel(cann.recurrent(r), circular_conv_direct(r.double(), cann.kernel.double()).float()) < 1e-5


def test_truncated_convolution_is_exact_only_at_full_size() -> None:
    n = 31
    cann = CANN(CANNParams(n=n), dtype=torch.float64)
    r = torch.rand(2, n, n, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    exact = circular_conv_direct(r, cann.kernel)
    errors = [_rel(circular_conv_truncated(r, cann.kernel, k), exact) for k in (3, 7, 15, 31)]
    assert errors[-1] < 1e-12
    assert all(e1 > e2 for e1, e2 in zip(errors, errors[1:], strict=False))  # error falls as K grows
    assert errors[0] > 0.1  # K = 3 cuts most of a 5-cell-wide kernel


def test_paper_bump_constants() -> None:
    # The closed-form bump amplitude and critical inhibition for the paper's parameters.
    p = CANNParams()
    assert critical_inhibition(p) == pytest.approx(45.97, abs=0.01)
    assert bump_amplitude(p) == pytest.approx(12.4907, abs=1e-4)


@pytest.mark.parametrize("dtype,tol", [(torch.float64, 1e-9), (torch.float32, 1e-6)])
def test_closed_form_bump_is_a_fixed_point(dtype: torch.dtype, tol: float) -> None:
    p = CANNParams()
    cann = CANN(p, dtype=dtype)
    U = cann.bump(1)
    peak0 = float(U.max())
    after = cann.run(U, 0.0, steps=100)
    assert abs(float(after.max()) - peak0) / peak0 < max(tol, 1e-6)
    # Profile matches U0 exp(-d^2 / (4 a^2)) built here from the formula, on toroidal distances.
    i = np.arange(p.n)
    d = np.minimum(np.abs(i - p.n // 2), p.n - np.abs(i - p.n // 2)) * 2 * np.pi / p.n
    U0 = (1 + math.sqrt(1 - p.k / critical_inhibition(p))) * p.A / (8 * math.pi * p.a**2 * p.k)
    expected = U0 * np.exp(-(d[:, None] ** 2 + d[None, :] ** 2) / (4 * p.a**2))
    assert np.abs(after[0].double().numpy() - expected).max() / U0 < max(tol, 1e-6) * 10


@pytest.mark.slow
@settings(max_examples=20, deadline=None)
@given(di=st.integers(-40, 40), dj=st.integers(-40, 40), seed=st.integers(0, 1000))
def test_translation_equivariance(di: int, dj: int, seed: int) -> None:
    cann = CANN(CANNParams(), dtype=torch.float64)
    gen = torch.Generator().manual_seed(seed)
    U = cann.bump(2) + torch.rand(2, 85, 85, generator=gen, dtype=torch.float64)
    drive = torch.rand(2, 85, 85, generator=gen, dtype=torch.float64)
    moved = cann.run(shift_state(U, di, dj), shift_state(drive, di, dj))
    reference = shift_state(cann.run(U, drive), di, dj)
    assert torch.allclose(moved, reference, rtol=0, atol=1e-11 * float(reference.abs().max()))


def _gaussian_drive(p: CANNParams, centre: tuple[float, float], amplitude: float) -> torch.Tensor:
    i = torch.arange(p.n, dtype=torch.float64)

    def axis(c: float) -> torch.Tensor:
        d = torch.remainder(i - c, p.n)
        return torch.minimum(d, p.n - d) * p.cell_rad

    d2 = axis(centre[0])[:, None] ** 2 + axis(centre[1])[None, :] ** 2
    return amplitude * torch.exp(-d2 / (4 * p.a**2))[None]


def _centre_col(U: torch.Tensor, p: CANNParams) -> float:
    """Bump centre (column offset from the start): sub-cell centroid of the rate-like U^2 within 2a.

    U^2 weights the bump (peak ~12.5) far above the hump a unit drive adds by itself, so a remote drive
    does not contaminate the centre estimate.
    """
    ref = torch.tensor([[p.centre, p.centre]])
    return float(decode_centroid(U**2, radius=2 * p.a_cells, around=ref)[0, 1]) - p.centre


@pytest.mark.parametrize("delta", [0.5, 1.0, 2.0])
def test_small_offset_drive_pulls_monotonically_with_finite_lag(delta: float) -> None:
    residuals = []
    for L in (1, 2, 4, 8, 16, 32):
        p = CANNParams(steps=L)
        cann = CANN(p, dtype=torch.float64)
        drive = _gaussian_drive(p, (p.centre, p.centre + delta), 1.0)
        U = cann.bump(1)
        positions = [0.0]
        for _ in range(L):
            U = cann.step(U, drive)
            positions.append(_centre_col(U, p))
        assert all(b >= a - 1e-12 for a, b in zip(positions, positions[1:], strict=False)), (
            "pull must be monotone"
        )
        residual = 1.0 - positions[-1] / delta
        assert 0.0 < residual < 1.0
        residuals.append(residual)
    assert all(r1 > r2 for r1, r2 in zip(residuals, residuals[1:], strict=False)), residuals


@pytest.mark.parametrize("distance,bound", [(4.0, 0.25), (5.0, 0.05)])
def test_remote_peak_pulls_far_less_than_a_coordinate_filter(distance: float, bound: float) -> None:
    p = CANNParams()
    cann = CANN(p, dtype=torch.float64)
    # Initial pull rate for a nearby peak: the fraction of a small displacement covered in one frame.
    small = 0.5
    near = cann.run(cann.bump(1), _gaussian_drive(p, (p.centre, p.centre + small), 1.0))
    gain = _centre_col(near, p) / small
    assert 0.1 < gain < 1.0
    r_s = distance * p.a_cells  # distance of the spurious peak in cells
    remote = cann.run(cann.bump(1), _gaussian_drive(p, (p.centre, p.centre + r_s), 1.0))
    cann_pull = _centre_col(remote, p)
    filter_pull = gain * r_s  # a first-order filter of the decoded coordinate: linear in the distance
    ratio = cann_pull / filter_pull
    # Measured: gain 0.61; at 4a the CANN moves 1.87 cells against the filter's 13.2 (ratio 0.142);
    # at 5a 0.46 cells against 16.5 (ratio 0.028).
    assert 0 <= ratio < bound, f"overlap-gated pull ratio {ratio:.3f} at r_s = {distance} a"


def test_recentre_and_decoders() -> None:
    cann = CANN(CANNParams(), dtype=torch.float64)
    U = cann.bump(2, centre=(30.0, 60.0))
    assert decode_argmax(U).tolist() == [[30, 60], [30, 60]]
    # Sub-cell centroid recovers an off-grid centre, also across the torus' seam.
    off = cann.bump(1, centre=(10.3, 84.6))
    c = decode_centroid(off, radius=3 * cann.params.a_cells)[0]
    assert float(c[0]) == pytest.approx(10.3, abs=0.02)
    assert float(c[1]) % 85 == pytest.approx(84.6, abs=0.02)
    moved, shift = recentre_on_peak(U)
    assert shift.tolist() == [[12, -18], [12, -18]]
    assert decode_argmax(moved).tolist() == [[42, 42], [42, 42]]


def test_carry_modes() -> None:
    base = CANNParams()
    U = CANN(base, dtype=torch.float64).bump(1, centre=(40.0, 45.0))
    peak = CANN(base.with_(recentre="peak"), dtype=torch.float64).carry(U)
    assert decode_argmax(peak).tolist() == [[42, 42]]
    est = CANN(base.with_(recentre="estimate"), dtype=torch.float64).carry(U, torch.tensor([[-2.0, 3.0]]))
    assert decode_argmax(est).tolist() == [[42, 42]]  # the grid moved by the estimate's offset
    none = CANN(base.with_(recentre="none"), dtype=torch.float64).carry(U)
    assert torch.equal(none, U)


def test_bad_parameters_are_named() -> None:
    with pytest.raises(ValueError, match="tau"):
        CANNParams(tau=0)
    with pytest.raises(ValueError, match="recentre"):
        CANNParams(recentre="sideways")
    with pytest.raises(ValueError, match="k_c"):
        bump_amplitude(CANNParams(k=100.0))


def test_canns_oracle_matches_when_available() -> None:
    """Optional oracle: PyPI ``canns`` (Python >= 3.12 only) runs the same equation.

    This machine runs Python 3.11, where ``canns`` cannot be installed, so the comparison is skipped here;
    the mapping is J0 = A / (sqrt(2 pi) a) on a grid built without the end point.
    """
    pytest.importorskip("canns", reason="optional oracle `canns` is not importable (it needs Python 3.12+)")
    pytest.skip("canns importable, but the oracle comparison was never validated against its API here")


@pytest.mark.parametrize("dtype,tol", [(torch.float64, 1e-12), (torch.float32, 1e-5)])
def test_numpy_path_matches_torch_path(dtype: torch.dtype, tol: float) -> None:
    """The tracker's single-threaded NumPy/SciPy path runs the same dynamics as the batched torch path."""
    cann = CANN(CANNParams(), dtype=dtype)
    gen = torch.Generator().manual_seed(3)
    U = cann.bump(2) + torch.rand(2, 85, 85, generator=gen, dtype=dtype)
    drive = torch.rand(2, 85, 85, generator=gen, dtype=dtype)
    ref = cann.run(U, drive)
    out = cann.run(U.numpy(), drive.numpy())
    assert isinstance(out, np.ndarray) and out.dtype == U.numpy().dtype
    assert np.abs(out - ref.numpy()).max() / np.abs(ref.numpy()).max() < tol
    moved = cann.carry(out)
    assert decode_argmax(torch.from_numpy(moved)).tolist() == [[42, 42], [42, 42]]
