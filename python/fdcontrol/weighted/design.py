"""Synthesis and certification of the weighted integrated problem (:mod:`~.weighted`).

:func:`synthesize_weighted` is the Riccati γ-iteration of :mod:`fdcontrol.synthesis.riccati` on
the augmented plant, which sensor noise (full-row-rank ``D21``) and an effort weight plus a
biproper ``W_e`` (full-column-rank ``D12``) make regular:

1. the loop shift: design for ``y₀ = y − D u`` (``D22`` dropped,
   :meth:`~.weighted.AugmentedPlant.generalized`);
2. :func:`~fdcontrol.synthesis.riccati.normalize`, :func:`~.riccati.gamma_iteration`;
3. the central controller at ``(1 + δ) γ_opt`` for ``δ`` in :data:`BACKOFFS` until one
   certifies (:func:`~.riccati.central_controller`, :func:`~.riccati.to_io_controller`);
4. the loop shift back (:class:`fdcontrol.synthesis.transforms.LoopShift`) and eq. (4)
   form with zero free gains;
5. the certificate (:func:`certify_weighted`): the closed loop of the augmented plant
   *with* ``D22`` and the delivered controller, formed from the signal equations, its
   stability and H∞ norms by :func:`fdcontrol.analysis.norms.hinf_peak`.

The delivered :class:`~fdcontrol.runtime.observer.ObserverController` reads the plant's own
``y`` and gives the plant's own ``u`` and ``r``; its states include copies of the weights'.
It is saved (:meth:`WeightedDesign.save`), discretised and run like any other.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fdcontrol.analysis.certify import CERTIFY_RTOL
from fdcontrol.analysis.discrete_norms import dhinf_peak
from fdcontrol.analysis.norms import hinf_peak
from fdcontrol.errors import ParameterError, SingularMatrixError, SynthesisError
from fdcontrol.runtime.controller import Controller
from fdcontrol.synthesis import riccati
from fdcontrol.synthesis.delivery import with_free_gains
from fdcontrol.synthesis.problem import Problem
from fdcontrol.synthesis.transforms import Chain, LoopShift, Tustin
from fdcontrol.systems.closed_loop import LOOP_RCOND
from fdcontrol.weighted.plant import AugmentedPlant, WeightedPlant

#: Back-offs ``δ`` of the central controller from γ_opt, tried from the smallest.
BACKOFFS = (1e-3, 1e-2, 3e-2)
#: Row groups and column groups of the certificate's per-channel norms.
ROW_GROUPS = ("z", "u", "e")
COLUMN_GROUPS = ("d", "v", "f")


@dataclass(frozen=True)
class WeightedLoop:
    """The weighted closed loop: state ``[x_aug; x_controller]``, inputs ``[d₀; v; f₀]``,
    outputs ``[W_z z; W_u u; W_e e]``."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


@dataclass(frozen=True)
class WeightedCertificate:
    """Stability and the H∞ norm of the weighted closed loop, computed independently (the
    per-block norms are :func:`channel_norms`). ``max_real_part`` is the largest ``Re λ``
    (1/s) of a continuous loop and the spectral radius ``max |z|`` of a discrete one."""

    stable: bool
    max_real_part: float
    gamma_verified: float
    peak_frequency: float
    converged: bool

    def within(self, gamma: float, rtol: float = CERTIFY_RTOL) -> bool:
        """Stable, converged and ``gamma_verified <= gamma (1 + rtol)``."""
        return self.stable and self.converged and self.gamma_verified <= gamma * (1.0 + rtol)


@dataclass(frozen=True)
class WeightedDesign:
    """Result of :func:`synthesize_weighted`.

    Attributes
    ----------
    weighted
        The weighted plant designed for.
    controller
        Eq. (4) in the plant's own signals (``y`` in, ``u`` and ``r`` out), SI units.
    gamma, gamma_opt
        The level the controller was formed at, ``(1 + backoff_used) γ_opt``, and γ_opt of
        the γ-iteration (relative tolerance 1e-6).
    gamma_verified, certified, certificate
        ``‖weighted loop‖∞`` computed independently; ``certified`` when the loop is stable
        and ``gamma_verified <= gamma (1 + 1e-3)``.
    timings
        Seconds in ``"solve"`` (γ-iteration and controller), ``"certify"`` and ``"total"``.
    """

    weighted: WeightedPlant
    controller: Controller
    gamma: float
    gamma_opt: float
    gamma_verified: float
    certified: bool
    certificate: WeightedCertificate
    backoff_used: float
    timings: dict[str, float]

    @property
    def plant_name(self) -> str:
        """Name of the unweighted plant."""
        return self.weighted.plant.name

    @property
    def signals(self) -> dict[str, list[tuple[str, str]]]:
        """Names and units of ``y``, ``u``, ``r`` (``r_<fault>``) for the controller file."""
        p = self.weighted.plant
        return {
            "y": list(zip(p.output_names, p.output_units, strict=True)),
            "u": list(zip(p.input_names, p.input_units, strict=True)),
            "r": [(f"r_{n}", u) for n, u in zip(p.fault_names, p.fault_units, strict=True)],
        }

    def save(
        self, path, *, discrete_dt: float | None = None, method: str = "zoh", cusum=None
    ) -> Path:
        """Write the controller file (``docs/controller-format.md``); provenance records γ,
        γ verified, the certificate, the plant and the weights' state counts."""
        from fdcontrol.controller_file import design_provenance, save_controller

        provenance = design_provenance(self)
        provenance["weights"] = {k: int(w.n) for k, w in self.weighted.weights.items()}
        return save_controller(
            path,
            self.controller,
            discrete_dt=discrete_dt,
            method=method,
            signals=self.signals,
            cusum=cusum,
            provenance=provenance,
        )

    def channel_norms(self) -> dict[tuple[str, str], float]:
        """The per-block norms of the weighted loop (:func:`channel_norms`)."""
        return channel_norms(self.weighted.augmented, self.controller)

    def summary(self) -> str:
        """A few lines: γ, its certificate, the controller's size and speed."""
        rows = [
            f"weighted design for {self.plant_name}: "
            f"{'certified' if self.certified else 'NOT CERTIFIED'}",
            f"  gamma {self.gamma:.6g} (gamma_opt {self.gamma_opt:.6g}, back-off "
            f"{self.backoff_used:g}); verified {self.gamma_verified:.6g}",
            f"  controller states {self.controller.n}, fastest mode "
            f"{self.controller.fastest_mode():.4g} rad/s",
        ]
        return "\n".join(rows)


def synthesize_weighted(
    weighted: WeightedPlant,
    *,
    backoff: float | str = "auto",
    require_certified: bool = True,
    dt: float | None = None,
    coordinates: str = "balanced",
) -> WeightedDesign:
    """Design the observer-controller (4) for a weighted plant by the Riccati γ-iteration.

    Parameters
    ----------
    weighted
        From :func:`fdcontrol.weighted.plant.weighted_plant`. The problem must be regular:
        sensor noise on every measurement, ``D12`` of full column rank (an effort weight with
        a feedthrough, or ``Dz`` of full column rank, and a biproper ``W_e``).
    backoff
        ``δ >= 0`` to form the controller at ``(1 + δ) γ_opt``, or ``"auto"``: the first of
        :data:`BACKOFFS` whose controller certifies.
    require_certified
        Raise when no controller certifies (default); else return the last one tried.
    dt
        ``None``: a continuous design. A sample time (s): the weighted problem held by the
        zero-order hold at ``dt`` (weights included) and solved exactly in its Tustin form
        (:class:`~fdcontrol.synthesis.transforms.Tustin`: the continuous γ-iteration on the
        bilinear image, the controller mapped back by ``K(z) = K_c(s)``), a
        :class:`~fdcontrol.runtime.DiscreteController` certified by the discrete H∞ norm.
    coordinates
        ``"balanced"`` (default): the states balanced for accuracy. ``"plant"``: the
        controller's state is the central controller's estimate of the augmented plant's
        state in the plant's own coordinates (balanced for the solve, mapped back), so
        that designs for neighbouring plants (a load, a speed) have states of the same
        meaning and their matrices can be interpolated (a scheduled controller).

    Raises
    ------
    SynthesisError
        The problem is not regular, the γ-iteration failed, or no controller certified.
    ParameterError
        ``backoff`` or ``dt`` is invalid.
    """
    t0 = time.perf_counter()
    ladder = _ladder(backoff)
    aug = weighted.augmented if dt is None else _discretized(weighted.augmented, dt)
    chain = _chain(aug)
    nu = weighted.plant.nu
    if coordinates not in ("balanced", "plant"):
        raise ParameterError(f"`coordinates` must be 'balanced' or 'plant', got {coordinates!r}")
    norm = riccati.normalize(_checked_generalized(chain.forward(aug)))
    iteration = riccati.gamma_iteration(norm.plant)
    gamma_opt = iteration.upper
    t_solve = time.perf_counter() - t0
    last, t_cert = None, 0.0
    for delta in ladder:
        t1 = time.perf_counter()
        level = riccati.level_test(norm.plant, (1.0 + delta) * gamma_opt)
        if not level.feasible:
            continue
        central = riccati.central_controller(norm.plant, level)
        io = riccati.to_io_controller(central, norm, nu)
        try:
            shifted = chain.back(io)
        except SynthesisError:
            continue
        if coordinates == "plant":
            shifted = shifted.with_state_scale(riccati.plant_state_scale(central, norm))
        controller = with_free_gains(shifted, np.zeros((io.n, nu)), np.zeros((aug.nf, nu)))
        t2 = time.perf_counter()
        t_solve += t2 - t1
        certificate = certify_weighted(aug, controller)
        t_cert += time.perf_counter() - t2
        last = (controller, level.gamma, certificate, delta)
        if certificate.within(level.gamma):
            break
    if last is None:
        raise SynthesisError(f"no back-off of {ladder} gives a feasible level above γ_opt")
    controller, gamma, certificate, delta = last
    certified = certificate.within(gamma)
    if require_certified and not certified:
        raise SynthesisError(
            f"weighted design not certified: ‖loop‖∞ = {certificate.gamma_verified:.6g} "
            f"against γ = {gamma:.6g} (stable: {certificate.stable})"
        )
    timings = {"solve": t_solve, "certify": t_cert, "total": time.perf_counter() - t0}
    return WeightedDesign(
        weighted,
        controller,
        gamma,
        gamma_opt,
        certificate.gamma_verified,
        certified,
        certificate,
        delta,
        timings,
    )


def _discretized(aug: AugmentedPlant, dt: float) -> AugmentedPlant:
    if isinstance(dt, bool) or not isinstance(dt, int | float) or not (np.isfinite(dt) and dt > 0):
        raise ParameterError(f"`dt` = {dt!r} is invalid: need a finite number > 0 (s)")
    return aug.discretize(float(dt))


def _chain(aug: AugmentedPlant) -> Chain:
    """The transforms to the problem the γ-iteration solves: the loop shift of ``D22``; for a
    discrete problem then its Tustin image and the loop shift of the feedthrough the map
    creates."""
    shift = LoopShift.of(aug)
    if aug.form == "continuous":
        return Chain((shift,))
    tustin = Tustin(aug.sample_time())
    image = tustin.forward(shift.forward(aug))
    return Chain((shift, tustin, LoopShift.of(image, name="loop shift (Tustin u → y)")))


def _ladder(backoff) -> tuple[float, ...]:
    if backoff == "auto":
        return BACKOFFS
    if isinstance(backoff, bool) or not isinstance(backoff, (int, float, np.floating)):
        raise ParameterError(f"`backoff` must be a number >= 0 or 'auto', got {backoff!r}")
    if not (np.isfinite(backoff) and backoff >= 0):
        raise ParameterError(f"`backoff` must be finite and >= 0, got {backoff!r}")
    return (float(backoff),)


def _checked_generalized(p: Problem) -> Problem:
    """The loop-shifted problem (:meth:`AugmentedPlant.generalized`), after the rank
    conditions of a regular problem."""
    g = LoopShift.of(p).forward(p)
    for what, m, axis, need, hint in (
        (
            "D12",
            g.D12,
            0,
            g.D12.shape[1],
            "add an effort weight W_u with a feedthrough and "
            "make W_e biproper (makeweight with hf > 0)",
        ),
        ("D21", g.D21, 1, g.D21.shape[0], "add sensor noise on every measurement"),
    ):
        rank, _ = riccati._scaled_rank(m, axis)
        if rank < need:
            raise SynthesisError(
                f"the weighted problem is not regular: {what} {m.shape} has rank {rank} < "
                f"{need} ({hint})"
            )
    return g


def weighted_loop(aug: Problem, k: Controller) -> WeightedLoop:
    """The closed loop of the augmented plant (with ``D22``) and ``k``, from the signal
    equations: ``y = C2 x + D21 w + D22 [u; r]`` and ``[u; r]`` from eq. (4), solved
    together (the algebraic loop through ``D22`` and ``D̂``).

    Raises
    ------
    SingularMatrixError
        The algebraic loop has no unique solution.
    """
    n, nk = aug.A.shape[0], k.n
    nu, nf = k.nu, k.nr
    # [u; r] = Kx x̂ + Ky y with u = ĉ x̂ + d̂ y and r = ĉr x̂ + d̂ru u + d̂ry y
    kx = np.vstack([k.c, k.c_r + k.d_ru @ k.c])
    ky = np.vstack([k.d, k.d_ry + k.d_ru @ k.d])
    loop = np.eye(nu + nf) - ky @ aug.D22
    if np.linalg.cond(loop) * LOOP_RCOND > 1:
        raise SingularMatrixError("the algebraic loop matrix I - K_y D22 is singular")
    v_x = np.linalg.solve(loop, np.hstack([ky @ aug.C2, kx]))
    v_w = np.linalg.solve(loop, ky @ aug.D21)
    y_x = np.hstack([aug.C2, np.zeros((aug.C2.shape[0], nk))]) + aug.D22 @ v_x
    y_w = aug.D21 + aug.D22 @ v_w
    a = np.block([[aug.A, np.zeros((n, nk))], [np.zeros((nk, n)), k.a]])
    a += np.vstack([aug.B2, np.hstack([k.b_u, np.zeros((nk, nf))])]) @ v_x
    a += np.vstack([np.zeros((n, y_x.shape[0])), k.b_y]) @ y_x
    b = np.vstack([aug.B1, np.zeros((nk, aug.B1.shape[1]))])
    b = b + np.vstack([aug.B2, np.hstack([k.b_u, np.zeros((nk, nf))])]) @ v_w
    b = b + np.vstack([np.zeros((n, y_w.shape[0])), k.b_y]) @ y_w
    c = np.hstack([aug.C1, np.zeros((aug.C1.shape[0], nk))]) + aug.D12 @ v_x
    d = aug.D11 + aug.D12 @ v_w
    return WeightedLoop(A=a, B=b, C=c, D=d)


def certify_weighted(aug: Problem, k: Controller) -> WeightedCertificate:
    """Stability and the H∞ norm of :func:`weighted_loop` (one Hamiltonian level-set run)."""
    loop = weighted_loop(aug, k)
    poles = np.linalg.eigvals(loop.A)
    if aug.form == "discrete":
        radius = float(np.max(np.abs(poles))) if poles.size else 0.0
        total = dhinf_peak(loop.A, loop.B, loop.C, loop.D, dt=aug.dt)
        return WeightedCertificate(
            stable=bool(radius < 1),
            max_real_part=radius,
            gamma_verified=total.norm,
            peak_frequency=total.frequency,
            converged=total.converged,
        )
    max_real = float(np.max(poles.real)) if poles.size else -np.inf
    total = hinf_peak(loop.A, loop.B, loop.C, loop.D)
    return WeightedCertificate(
        stable=bool(max_real < 0),
        max_real_part=max_real,
        gamma_verified=total.norm,
        peak_frequency=total.frequency,
        converged=total.converged,
    )


def channel_norms(aug: AugmentedPlant, k: Controller) -> dict[tuple[str, str], float]:
    """H∞ norm of each block of :func:`weighted_loop`: keys ``(rows, cols)`` with ``rows`` in
    ``"z", "u", "e"`` (``W_z z``, ``W_u u``, ``W_e e``) and ``cols`` in ``"d", "v", "f"``
    (``d₀``, noise, ``f₀``); an empty block has norm 0. Raises ``SynthesisError`` when a
    norm computation does not converge."""
    loop = weighted_loop(aug, k)
    out: dict[tuple[str, str], float] = {}
    for r in ROW_GROUPS:
        for c in COLUMN_GROUPS:
            rows, cols = aug.rows(r), aug.columns(c)
            if rows.stop == rows.start or cols.stop == cols.start:
                out[(r, c)] = 0.0
                continue
            peak = hinf_peak(loop.A, loop.B[:, cols], loop.C[rows], loop.D[rows, cols])
            if not peak.converged:
                raise SynthesisError(f"the H∞ norm of block {r} <- {c} did not converge")
            out[(r, c)] = peak.norm
    return out
