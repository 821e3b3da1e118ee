"""The last steps of a design: a controller of the problem becomes the user's, certified.

:class:`Delivery` holds the user's plant, the chain of transforms that made the solver's
problem, and the settings. :meth:`Delivery.deliver` maps a controller the solver returned
back through the chain (in reverse), applies the free gains ``B̂u``, ``D̂ru`` of Lemma 3.2
(:func:`with_free_gains`, :func:`stabilizing_b_u`) and certifies the closed loop of the
*user's* plant independently (:func:`fdcontrol.analysis.certify.certify`). Every solver path
delivers through it, so certification always comes last and always on the plant as given.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from fdcontrol.analysis.certify import Certificate, certify
from fdcontrol.errors import SynthesisError
from fdcontrol.runtime.controller import Controller
from fdcontrol.synthesis.options import SynthesisOptions, matrix
from fdcontrol.synthesis.reconstruct import ReconstructionReport
from fdcontrol.synthesis.transforms import Chain, LoopShift
from fdcontrol.systems.plant import Plant


@dataclass(frozen=True)
class Delivered:
    """One candidate controller delivered for the user's plant and certified.

    ``controller`` is the observer-controller (4) for the plant; ``shifted_controller`` the
    one for the loop-shifted measurement ``y₀ = y - D u`` (the chain undone but its first
    loop shift), with the same free gains; ``io_shifted`` that controller without them;
    ``gamma`` the bound the solver proved (``gamma_min`` the minimum it found);
    ``report`` the reconstruction's condition numbers (NaN for a Riccati controller);
    ``solutions`` the LMI solves behind it; ``chain`` the transforms it was mapped back
    through; the rest say how it was chosen (``cut_short``: a regularised Riccati ladder that
    numerics stopped, :mod:`fdcontrol.synthesis.riccati_path`).
    """

    controller: Controller
    shifted_controller: Controller
    io_shifted: Controller
    certificate: Certificate
    report: ReconstructionReport
    gamma: float
    gamma_min: float | None
    solutions: list = field(default_factory=list)
    conditioning: str = ""
    backoff_used: float | None = None
    backoff_reason: str = ""
    reconstruct_seconds: float = 0.0
    certify_seconds: float = 0.0
    tradeoff: tuple = ()
    chain: Chain | None = None
    cut_short: bool = False

    @property
    def certified(self) -> bool:
        """Stable and ``‖T_inf‖∞ <= γ (1 + 1e-3)``."""
        return self.certificate.within(self.gamma)


@dataclass(frozen=True)
class Delivery:
    """Maps solver controllers back to the user's plant and certifies them (module docstring).

    ``chain`` must start with the loop shift of the plant's ``D`` (:meth:`shifted` undoes the
    rest of it).
    """

    plant: Plant
    chain: Chain
    options: SynthesisOptions

    def with_chain(self, chain: Chain) -> Delivery:
        """The same delivery through another chain (the LMI path's rebalanced one)."""
        return Delivery(self.plant, chain, self.options)

    @property
    def loop_shift(self) -> LoopShift:
        """The chain's first step, the loop shift of the plant's ``D``."""
        first = self.chain.steps[0]
        assert isinstance(first, LoopShift)
        return first

    def shifted(self, k: Controller) -> Controller:
        """A solver controller mapped back to the plant with ``D = 0`` (all but the loop shift
        of the plant's ``D`` undone), free gains zero."""
        return self.chain.back(k, stop=1)

    def free_gains(self, io: Controller) -> tuple[Controller, Controller]:
        """The controller for the true plant and the loop-shifted one (``io``), with the free
        gains of the options (``b_u="stabilizing"``: computed for the true controller)."""
        plant, options = self.plant, self.options
        n, nu, nf = io.n, plant.B.shape[1], plant.Bf.shape[1]
        io_true = self.loop_shift.back(io)
        if isinstance(options.b_u, str):  # "stabilizing", the one name `check` accepts
            b_u = stabilizing_b_u(
                io_true.matrices()["a"], io_true.matrices()["c"], discrete=io.dt is not None
            )
        else:
            b_u = matrix(options.b_u, (n, nu))
        d_ru = matrix(options.d_ru, (nf, nu))
        return with_free_gains(io_true, b_u, d_ru), with_free_gains(io, b_u, d_ru)

    def deliver(
        self,
        k: Controller,
        gamma: float,
        require_certified: bool = True,
        report: ReconstructionReport | None = None,
    ) -> Delivered:
        """Map the solver controller ``k`` back, apply the free gains and certify it against
        the bound ``gamma``; with ``require_certified``, raise unless certified."""
        t_rec = time.perf_counter()
        io_shifted = self.shifted(k)
        controller, shifted = self.free_gains(io_shifted)
        t_cert = time.perf_counter()
        certificate = certify(self.plant, controller)
        if require_certified and not certificate.within(gamma):
            cond = float("nan") if report is None else report.cond_i_minus_xy
            raise SynthesisError(
                f"design failed certification: LMI bound γ = {gamma:.6g}, but the closed "
                f"loop has ‖T_inf‖∞ = {certificate.gamma_verified:.6g} (stable: "
                f"{certificate.stable}); cond(I - XY) = {cond:.3g}. "
                "Try backoff > 0 or a pole region."
            )
        nan = float("nan")
        return Delivered(
            controller=controller,
            shifted_controller=shifted,
            io_shifted=io_shifted,
            certificate=certificate,
            report=report or ReconstructionReport(nan, nan, nan, nan, nan),
            gamma=gamma,
            gamma_min=None,
            reconstruct_seconds=t_cert - t_rec,
            certify_seconds=time.perf_counter() - t_cert,
            chain=self.chain,
        )


def with_free_gains(k: Controller, b_u: np.ndarray, d_ru: np.ndarray) -> Controller:
    """Eq. (4) matrices from the controller from ``y`` to ``[u; r]`` (free gains zero) and the
    free gains ``B̂u`` (n x nu), ``D̂ru`` (nf x nu) of Lemma 3.2: ``Â = Ā - B̂u Ĉ``,
    ``B̂y = B̄y - B̂u D̂``, ``Ĉr = C̄r - D̂ru Ĉ``, ``D̂ry = D̄ry - D̂ru D̂``, which leave the
    closed loop unchanged (13)."""
    m = k.matrices()
    return k.with_matrices(
        a=m["a"] - b_u @ m["c"],
        b_u=b_u,
        b_y=m["b_y"] - b_u @ m["d"],
        c_r=m["c_r"] - d_ru @ m["c"],
        d_ru=d_ru,
        d_ry=m["d_ry"] - d_ru @ m["d"],
    )


def stabilizing_b_u(a_bar: np.ndarray, c: np.ndarray, discrete: bool = False) -> np.ndarray:
    """A gain ``B̂u`` with ``Ā - B̂u Ĉ`` Hurwitz (``b_u="stabilizing"`` of ``synthesize``);
    with ``discrete``, Schur (``|λ| < 1``): the Kalman gain ``Ā P Ĉᵀ (I + Ĉ P Ĉᵀ)⁻¹`` of the
    discrete filter Riccati equation with a tiny state weight, which mirrors the poles outside
    the unit circle to ``1/λ̄`` and barely moves the others (continuous: ``B̂u = P Ĉᵀ``,
    mirroring unstable poles into the left half-plane).

    Raises
    ------
    SynthesisError
        ``(Ā, Ĉ)`` is not detectable, so no such gain exists.
    """
    n, nu = a_bar.shape[0], c.shape[0]

    def stable(a):
        lam = np.linalg.eigvals(a)
        return bool(np.max(np.abs(lam)) < 1) if discrete else bool(np.max(lam.real) < 0)

    if n == 0 or stable(a_bar):
        return np.zeros((n, nu))
    scale = np.linalg.norm(c, 2)
    c_n = c / scale if scale > 0 else c
    riccati_eq = scipy.linalg.solve_discrete_are if discrete else scipy.linalg.solve_continuous_are
    try:
        p = riccati_eq(a_bar.T, c_n.T, 1e-9 * np.eye(n), np.eye(nu))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SynthesisError(f"no stabilising B̂u: (Ā, Ĉ) is not detectable ({exc})") from exc
    if discrete:
        gain = a_bar @ p @ c_n.T @ np.linalg.inv(np.eye(nu) + c_n @ p @ c_n.T)
    else:
        gain = p @ c_n.T
    b_u = gain / (scale if scale > 0 else 1.0)
    if not stable(a_bar - b_u @ c):
        raise SynthesisError("no stabilising B̂u: (Ā, Ĉ) is not detectable")
    return b_u


def signals(plant: Plant) -> dict[str, list[tuple[str, str]]]:
    """Names and units of ``y``, ``u`` and ``r`` (one residual per fault) from the plant."""
    p = plant
    return {
        "y": list(zip(p.output_names, p.output_units, strict=True)),
        "u": list(zip(p.input_names, p.input_units, strict=True)),
        "r": [(f"r_{name}", unit) for name, unit in zip(p.fault_names, p.fault_units, strict=True)],
    }
