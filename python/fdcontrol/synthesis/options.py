"""The settings of :func:`~fdcontrol.synthesis.synthesize.synthesize`, checked and recorded.

:class:`SynthesisOptions` holds every setting of a design: the common ones, which
``synthesize`` also takes as keywords (``gamma``, ``backoff``, the pole region ``alpha``,
``rho``, ``min_damping``, ``radius``, ``strictly_proper``, the free gains ``b_u``, ``d_ru``,
``method``, ``require_certified``), and the rare ones, which only it carries (scaling, LMI
margins and conditioning, solver and backend, ``max_speed``, ``discrete_form``, the size
budget ``max_states``). :func:`check` validates them against a plant and resolves the
defaults; ``synthesize(plant, options=design.options)`` repeats a design.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from fdcontrol._arrays import as_matrix
from fdcontrol.errors import InputError, ParameterError, SynthesisError
from fdcontrol.synthesis import time_base
from fdcontrol.synthesis.regions import PoleRegion
from fdcontrol.systems.plant import Plant

#: Values of ``method`` and ``backend``.
METHODS = ("auto", "lmi", "riccati", "riccati-regularized")
BACKENDS = ("conic", "cvxpy")
#: Solvers of the cvxpy formulation that take semidefinite programs (``solver``).
SDP_SOLVERS = ("CLARABEL", "SCS", "CVXOPT", "MOSEK", "COPT", "SDPA")
#: Largest ``backoff`` δ (γ at most this many times γ_min above it).
MAX_BACKOFF = 1e6
#: Largest ``alpha`` and ``rho`` relative to ``max(1, ‖A‖₂)`` of the plant (1/s, rad/s): a
#: region that far beyond the plant's own dynamics makes the LMI data overflow.
MAX_REGION_RATIO = 1e8
#: Default size budgets (states of the plant): beyond them a design takes minutes to hours
#: (the LMI's interior-point cost grows like n^6, the Riccati path's and the certificate's
#: like n^3 per Hamiltonian); ``SynthesisOptions(max_states=...)`` raises them.
MAX_STATES_LMI = 50
MAX_STATES_RICCATI = 150

#: A free gain as recorded in :class:`SynthesisOptions`: rows of floats (exact and hashable).
Rows = tuple[tuple[float, ...], ...]


@dataclass(frozen=True)
class SynthesisOptions:
    """Every setting of a design, as checked: the record that repeats it.

    Common settings (also keywords of :func:`~fdcontrol.synthesis.synthesize.synthesize`):
    ``gamma``, ``backoff``, ``alpha``, ``rho``, ``min_damping``, ``radius``,
    ``strictly_proper``, ``b_u``, ``d_ru``, ``method``, ``require_certified``. Rare settings
    (here only): ``scale``, ``margin``, ``separation``, ``conditioning``, ``solver``,
    ``solver_options``, ``backend``, ``max_speed``, ``discrete_form``, ``max_states``; their
    meaning is in the docstring of ``synthesize``.

    Numbers are floats; a free gain ``b_u`` or ``d_ru`` given as a matrix is kept as a tuple
    of rows of floats (exact), ``b_u`` may also be ``"stabilizing"``, and ``None`` stands for
    the zero default. ``solver_options`` is a copy of the dict given (compared, not hashed).
    """

    gamma: float | None = None
    backoff: float | str = "auto"
    alpha: float | None = None
    rho: float | None = None
    min_damping: float | None = None
    strictly_proper: bool = False
    b_u: str | Rows | None = None
    d_ru: Rows | None = None
    scale: bool = True
    margin: float = 1e-7
    separation: float = 1.1
    conditioning: str = "xy-bound"
    solver: str = "CLARABEL"
    solver_options: dict | None = field(default=None, hash=False)
    require_certified: bool = True
    method: str = "auto"
    backend: str = "conic"
    max_speed: float | None = None
    radius: float | None = None
    discrete_form: str = "auto"
    max_states: int | None = None

    @property
    def region(self) -> PoleRegion:
        """The closed-loop pole region of ``alpha`` (1/s), ``rho`` (rad/s), ``min_damping``
        and, in discrete time, ``radius``."""
        return PoleRegion(
            alpha=self.alpha, rho=self.rho, min_damping=self.min_damping, radius=self.radius
        )

    def with_(self, **changes) -> SynthesisOptions:
        """These options with some settings changed (not checked: :func:`check` does that)."""
        return replace(self, **changes)


#: The names of every setting.
OPTION_NAMES = tuple(f.name for f in fields(SynthesisOptions))
#: The settings :func:`~fdcontrol.synthesis.synthesize.synthesize` takes as keywords.
COMMON_NAMES = (
    "gamma",
    "backoff",
    "alpha",
    "rho",
    "min_damping",
    "radius",
    "strictly_proper",
    "b_u",
    "d_ru",
    "method",
    "require_certified",
)


def check(plant: Plant, **options: Any) -> SynthesisOptions:
    """Check the settings (keywords named as the fields of :class:`SynthesisOptions`) and the
    plant; return them recorded, the defaults filled in and ``discrete_form`` resolved.

    Scalars must be finite (``0 <= backoff <= MAX_BACKOFF``, ``margin >= 0``,
    ``separation = κ >= 1``, ``gamma > 0``, ``alpha >= 0`` in 1/s, ``rho > 0`` in rad/s, both
    below :data:`MAX_REGION_RATIO` times the plant's ``max(1, ‖A‖₂)``, ``0 < min_damping <
    1``); the plant must have states and measurements and be stabilisable from ``u`` and
    detectable from ``y`` (PBH); ``b_u`` must be ``n x nu`` or ``"stabilizing"`` and ``d_ru``
    ``nf x nu`` (the free gains of Lemma 3.2).

    Raises
    ------
    ParameterError
        A setting is out of range (the message names it).
    InputError
        ``plant`` is not a plant, or has no state or no measurement.
    SynthesisError
        The plant is not stabilisable or not detectable (the message names the modes).
    """
    unknown = sorted(set(options) - set(OPTION_NAMES))
    if unknown:
        raise ParameterError(f"unknown setting(s) {', '.join(unknown)}; known: {OPTION_NAMES}")
    o = {**{f.name: f.default for f in fields(SynthesisOptions)}, **options}
    _check_plant_shape(plant)
    if o["backoff"] != "auto":
        o["backoff"] = _scalar(
            "backoff",
            o["backoff"],
            lambda v: 0 <= v <= MAX_BACKOFF,
            f"need 'auto' or a finite number in [0, {MAX_BACKOFF:g}]",
        )
    if o["max_speed"] is not None:
        o["max_speed"] = _scalar(
            "max_speed", o["max_speed"], lambda v: v > 0, "need a number > 0 (rad/s)"
        )
    o["max_states"] = max_states = _max_states(o["max_states"])
    for name, allowed in (("method", METHODS), ("backend", BACKENDS)):
        if o[name] not in allowed:
            raise ParameterError(f"`{name}` must be one of {allowed}, got {o[name]!r}")
    if not isinstance(o["solver"], str) or o["solver"].upper() not in SDP_SOLVERS:
        raise ParameterError(
            f"`solver` = {o['solver']!r} is not a semidefinite solver of cvxpy; one of "
            f"{SDP_SOLVERS}"
        )
    riccati_asked = str(o["method"]).startswith("riccati")
    has_region = any(o[k] is not None for k in ("alpha", "rho", "min_damping"))
    if riccati_asked and (has_region or o["strictly_proper"]):
        raise ParameterError(
            f"`method` = {o['method']!r} imposes neither a pole region nor a strictly proper "
            "controller: use method='lmi' (or 'auto') with alpha, rho, min_damping or "
            "strictly_proper"
        )
    # The size budget before any O(n^3) work (‖A‖₂ below, the PBH tests): the loosest budget
    # of the paths these settings allow (synthesize checks the chosen path's again).
    lmi_only = o["method"] == "lmi" or has_region or bool(o["strictly_proper"])
    check_budget(plant.A.shape[0], "lmi" if lmi_only else "riccati", max_states)
    o["margin"] = _scalar("margin", o["margin"], lambda v: v >= 0, "need a finite number >= 0")
    o["separation"] = _scalar(
        "separation", o["separation"], lambda v: v >= 1, "need a finite κ >= 1"
    )
    if o["conditioning"] not in ("xy-bound", "feasibility"):
        raise ParameterError(
            f"`conditioning` must be 'xy-bound' or 'feasibility', got {o['conditioning']!r}"
        )
    if o["gamma"] is not None:
        o["gamma"] = _scalar("gamma", o["gamma"], lambda v: v > 0, "need a finite number > 0")
    region = _pole_region(plant, o["alpha"], o["rho"], o["min_damping"], o["radius"])
    o.update(
        alpha=region.alpha, rho=region.rho, min_damping=region.min_damping, radius=region.radius
    )
    _check_domain(plant, o)
    if plant.dt is not None:
        o["discrete_form"] = time_base.resolve_form(
            plant, o["discrete_form"], region, o["strictly_proper"]
        )
    _check_plant(plant)
    n, nu, nf = plant.A.shape[0], plant.B.shape[1], plant.Bf.shape[1]
    if isinstance(o["b_u"], str) and o["b_u"] != "stabilizing":
        raise ParameterError(f"`b_u` must be a matrix or 'stabilizing', got {o['b_u']!r}")
    if o["b_u"] is not None and not isinstance(o["b_u"], str):
        o["b_u"] = _rows(as_matrix("b_u", o["b_u"], n, nu, f"(n, nu) = ({n}, {nu})"))
    if o["d_ru"] is not None:
        o["d_ru"] = _rows(as_matrix("d_ru", o["d_ru"], nf, nu, f"(nf, nu) = ({nf}, {nu})"))
    if o["solver_options"] is not None:
        o["solver_options"] = dict(o["solver_options"])
    return SynthesisOptions(**o)


def check_budget(n: int, path: str, max_states: int | None) -> None:
    """Refuse a plant of more than the size budget of ``path`` (``"lmi"`` or a Riccati
    path) before any work: :data:`MAX_STATES_LMI`, :data:`MAX_STATES_RICCATI`, or
    ``max_states`` (``SynthesisOptions.max_states``) when given.

    Raises
    ------
    ParameterError
        ``n`` exceeds the budget (the message gives the estimated cost and how to raise it).
    """
    default = MAX_STATES_LMI if path == "lmi" else MAX_STATES_RICCATI
    budget = default if max_states is None else max_states
    if n <= budget:
        return
    cost = (
        "the interior-point cost of LMI (12) grows like n^6: minutes at n = 60, hours beyond"
        if path == "lmi"
        else "each Hamiltonian Schur form costs n^3 and a γ-iteration needs dozens: minutes "
        "at n = 200"
    )
    raise ParameterError(
        f"the plant has n = {n} states, above the size budget of {budget} of the {path} path "
        f"({cost}); pass options=SynthesisOptions(max_states={n}) to run it anyway"
    )


def rows(m: np.ndarray) -> Rows:
    """A matrix as a recorded free gain."""
    return _rows(m)


def _rows(m: np.ndarray) -> Rows:
    return tuple(tuple(row) for row in m.tolist())


def matrix(recorded: Rows | None, shape: tuple[int, int]) -> np.ndarray:
    """A recorded free gain as an array (``None``: zeros)."""
    if recorded is None:
        return np.zeros(shape)
    return np.array(recorded, dtype=np.float64).reshape(shape)


def _max_states(value: object) -> int | None:
    """``max_states`` as an int (``None`` kept), or a :class:`ParameterError`."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ParameterError(f"`max_states` = {value!r} is invalid: need an int")
    return int(value)


def _scalar(name: str, value, ok, words: str) -> float:
    """``value`` as a float, or a :class:`ParameterError` naming ``name`` and ``words``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ParameterError(f"`{name}` = {value!r} is invalid: {words}")
    value = float(value)
    if not (np.isfinite(value) and ok(value)):
        raise ParameterError(f"`{name}` = {value!r} is invalid: {words}")
    return value


def _check_domain(plant: Plant, o: dict) -> None:
    """Settings that exist in one time domain only."""
    if plant.dt is None:
        if o["radius"] is not None:
            raise ParameterError("`radius` (|z| <= radius) is for discrete-time plants only")
        if o["discrete_form"] != "auto":
            raise ParameterError("`discrete_form` is for discrete-time plants only")
        return
    unsupported = {
        "max_speed": o["max_speed"] is not None,
        f"method={o['method']!r}": o["method"] not in ("auto", "lmi"),
    }
    bad = [name for name, given in unsupported.items() if given]
    if bad:
        raise ParameterError(
            f"discrete-time plant (dt = {plant.dt!r} s): {', '.join(bad)} not supported; the "
            "discrete synthesis is LMI (12) with the regions alpha, radius, rho, min_damping"
        )


def _pole_region(plant: Plant, alpha, rho, min_damping, radius=None) -> PoleRegion:
    scale = max(1.0, float(np.linalg.norm(plant.A, 2))) if plant.A.size else 1.0
    dt = plant.dt
    if dt is not None:
        scale = max(scale, 1.0 / float(dt))
    top = MAX_REGION_RATIO * scale
    if alpha is not None:
        alpha = _scalar(
            "alpha", alpha, lambda v: 0 <= v <= top, f"need a finite number in [0, {top:.3g}] (1/s)"
        )
    if rho is not None:
        rho = _scalar(
            "rho", rho, lambda v: 0 < v <= top, f"need a number in (0, {top:.3g}] (rad/s)"
        )
    if min_damping is not None:
        # ζ = 1 is the negative real axis: the sector LMI degenerates and is never strict.
        min_damping = _scalar("min_damping", min_damping, lambda v: 0 < v < 1, "need 0 < ζ < 1")
    if radius is not None:
        radius = _scalar("radius", radius, lambda v: 0 < v <= 1, "need 0 < radius <= 1")
    return PoleRegion(alpha=alpha, rho=rho, min_damping=min_damping, radius=radius)


def _check_plant_shape(plant: object) -> None:
    """A plant with at least one state and one measurement (InputError otherwise)."""
    if not isinstance(plant, Plant):
        raise InputError(f"`plant` must be a fdcontrol.Plant; got {type(plant).__name__}")
    if plant.A.shape[0] == 0:
        raise InputError(
            f"plant {plant.name!r} has no states: there is no observer to design (a static problem)"
        )
    if plant.C.shape[0] == 0:
        raise InputError(
            f"plant {plant.name!r} has no measurement (ny = 0): an observer needs at least one"
        )


def _check_plant(plant: Plant) -> None:
    """Reject plants no controller can stabilise, naming the failing modes (PBH)."""
    bad_u = plant.unstabilizable_modes()
    if len(bad_u):
        raise SynthesisError(
            f"plant {plant.name!r} is not stabilisable from u: "
            f"uncontrollable modes with Re λ >= 0: {_modes(bad_u)}"
        )
    bad_y = plant.undetectable_modes()
    if len(bad_y):
        raise SynthesisError(
            f"plant {plant.name!r} is not detectable from y: "
            f"unobservable modes with Re λ >= 0: {_modes(bad_y)}"
        )


def _modes(modes) -> str:
    return ", ".join(f"{complex(m):.6g}" for m in modes)
