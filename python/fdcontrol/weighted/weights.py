"""Frequency weights for the weighted integrated design: validated state-space weights.

A weight is a stable, proper, continuous-time LTI system ``W(s) = C (sI − A)⁻¹ B + D`` that
shapes a signal of the integrated problem (:mod:`fdcontrol.weighted.plant`): an output weight
scales ``z``, ``u`` or the fault-estimation error ``e = r − f`` by how much each frequency
matters; an input weight gives ``d`` or ``f`` its spectrum. Frequencies are in rad/s unless a
name says Hz.

:func:`as_weight` turns what a control engineer writes (a number, a matrix, a ``(num, den)``
pair, ``scipy.signal.lti``, a python-control ``StateSpace``/``TransferFunction``, a
:class:`Weight`) into a :class:`Weight` and refuses, with an error naming the weight, one that
is unstable, improper, discrete-time or of the wrong size. :func:`makeweight` is MATLAB's
``makeweight`` (DC gain, crossover, high-frequency gain); :func:`first_order` and
:func:`second_order` are the plain low-/high-shelf forms.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal

from fdcontrol._arrays import as_matrix, real_array
from fdcontrol.analysis.norms import freqresp
from fdcontrol.errors import InputError, ParameterError, ShapeError

#: A weight is stable when every pole has ``Re λ < −margin``, ``margin = STABILITY_TOL·max(1,
#: |λ|) + ROUNDING·ε·‖A‖_F`` (1/s, ``ε`` the machine epsilon): clear of the axis relative to
#: the pole itself, and by more than the rounding of a pole of ``A``. A stiff stable weight
#: (poles -1 and -1e12) passes; an integrator, computed within rounding of 0, does not.
STABILITY_TOL = 1e-9
ROUNDING = 100.0
#: Largest ``order`` of :func:`makeweight`: its pole of multiplicity ``order`` is computed only
#: to about ``ε^(1/order)`` relative, and a weight's states add to every synthesis.
MAX_ORDER = 10
#: Largest number of channels of a weight (``size`` of :func:`as_weight`) and of states: its
#: matrices are dense, ``size²`` entries.
MAX_CHANNELS = 4096
MAX_STATES = 2048
#: Largest ratio of the two shelves ``dc``, ``hf`` of :func:`makeweight`, :func:`first_order`
#: and :func:`second_order` (both > 0): the smaller shelf is ``D + C (−A)⁻¹ B``, a sum that
#: loses ``ε · ratio`` of it to rounding (2e-4 at 1e12).
MAX_SHELF_RATIO = 1e12


@dataclass(frozen=True, eq=False)
class Weight:
    """A stable proper continuous-time weight ``W(s) = C (sI − A)⁻¹ B + D``.

    Attributes
    ----------
    A, B, C, D
        State-space matrices (``A`` in 1/s); read-only float64 arrays.
    name
        What the weight shapes (``"W_e"``, ...), used in every error message.

    Build one with :func:`as_weight`, :func:`makeweight`, :func:`first_order`,
    :func:`second_order` or :meth:`Weight.static`; the constructor checks shapes,
    finiteness and stability (``ShapeError``, ``NonFiniteError``, ``ParameterError``).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    name: str = "W"

    def __post_init__(self) -> None:
        a = as_matrix(f"{self.name}.A", self.A)
        n = a.shape[0]
        a = as_matrix(f"{self.name}.A", a, n, n, f"square ({n} x {n})")
        b = as_matrix(f"{self.name}.B", self.B, n, None, f"{n} x m (rows as A)")
        c = as_matrix(f"{self.name}.C", self.C, None, n, f"p x {n} (columns as A)")
        d = as_matrix(
            f"{self.name}.D", self.D, c.shape[0], b.shape[1], f"{c.shape[0]} x {b.shape[1]} (p x m)"
        )
        for key, value in zip("ABCD", (a, b, c, d), strict=True):
            value = np.array(value, dtype=np.float64, copy=True)
            value.flags.writeable = False
            object.__setattr__(self, key, value)
        if n > MAX_STATES:
            raise ParameterError(
                f"weight `{self.name}` has {n} states, more than the budget of {MAX_STATES}"
            )
        if n:
            _check_stable(a, self.name)

    @classmethod
    def static(cls, gain, name: str = "W") -> Weight:
        """A constant gain matrix (no states)."""
        d = as_matrix(name, gain)
        return cls(np.zeros((0, 0)), np.zeros((0, d.shape[1])), np.zeros((d.shape[0], 0)), d, name)

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def inputs(self) -> int:
        """Number of inputs ``m``."""
        return self.B.shape[1]

    @property
    def outputs(self) -> int:
        """Number of outputs ``p``."""
        return self.C.shape[0]

    def freqresp(self, omega) -> np.ndarray:
        """``W(jω)`` at the frequencies ``omega`` (rad/s), shape ``(len(omega), p, m)``."""
        return freqresp(self.A, self.B, self.C, self.D, omega)

    def renamed(self, name: str) -> Weight:
        """The same weight under another name."""
        return Weight(self.A, self.B, self.C, self.D, name)


def _check_stable(a: np.ndarray, name: str) -> None:
    """:class:`ParameterError` unless every pole of ``a`` is clear of the imaginary axis by
    the margin of :data:`STABILITY_TOL`. Computed on ``a / s`` (``s`` its largest entry), so
    that no norm overflows and LAPACK sees unit scale."""
    scale = float(np.max(np.abs(a)))
    unit = a / scale if scale > 0 else a
    poles = np.linalg.eigvals(unit)
    rounding = ROUNDING * np.finfo(float).eps * float(np.linalg.norm(unit))
    floor = 1.0 / scale if scale > 0 else 1.0
    margin = STABILITY_TOL * np.maximum(floor, np.abs(poles)) + rounding
    worst = int(np.argmax(poles.real + margin))
    if not poles[worst].real < -margin[worst]:
        unit_scale = scale if scale > 0 else 1.0
        pole, bound = complex(poles[worst]) * unit_scale, float(margin[worst]) * unit_scale
        raise ParameterError(
            f"weight `{name}` is not stable: pole {pole:.6g} 1/s has Re >= -{bound:.3g} "
            "(within rounding of the imaginary axis or right of it); a weight must be "
            "stable: move integrators to -ε"
        )


def block_diagonal(weights: Sequence[Weight], name: str) -> Weight:
    """``diag(W1, W2, ...)``: channels side by side, states stacked in order."""
    if not weights:
        raise InputError(f"`{name}`: need at least one weight")
    return Weight(
        scipy.linalg.block_diag(*[w.A for w in weights]),
        scipy.linalg.block_diag(*[w.B for w in weights]),
        scipy.linalg.block_diag(*[w.C for w in weights]),
        scipy.linalg.block_diag(*[w.D for w in weights]),
        name,
    )


def as_weight(value, name: str, size: int | None = None, *, side: str = "square") -> Weight:
    """``value`` as a validated :class:`Weight` named ``name``.

    Parameters
    ----------
    value
        A number (``size x size`` scaled identity), a 2-D array (static gain), a
        ``(num, den)`` pair of polynomial coefficients (highest power first), a
        ``scipy.signal.lti``, a python-control ``StateSpace``/``TransferFunction``
        (continuous), a :class:`Weight`, or a sequence of these (one per channel, placed on
        the diagonal).
    name
        Name of the weight in errors, e.g. ``"W_e"``.
    size
        Number of channels the weight must act on. A single-input single-output weight is
        repeated on the diagonal to this size.
    side
        Which dimension must equal ``size``: ``"square"`` (both), ``"inputs"`` (an output
        weight: it reads ``size`` channels, may produce any number) or ``"outputs"`` (an
        input weight: it produces ``size`` channels from any number).

    Raises
    ------
    ParameterError
        The weight is unstable, improper, discrete-time, or its denominator is zero; ``size``
        is not an integer in ``1..MAX_CHANNELS``, or the weight exceeds :data:`MAX_STATES`.
    ShapeError
        The weight does not fit ``size``.
    InputError
        ``value`` is of no type above, or has complex coefficients.
    """
    if size is not None:
        size = _size(size, name)
    if _is_channel_list(value):
        if len(value) > MAX_CHANNELS:
            raise ParameterError(
                f"weight `{name}` lists {len(value)} channels, more than the budget of "
                f"{MAX_CHANNELS}"
            )
        w = block_diagonal([_single(v, f"{name}[{i}]") for i, v in enumerate(value)], name)
    else:
        w = _single(value, name)
    if size is None:
        return w
    if w.inputs == 1 and w.outputs == 1 and size != 1:
        if w.n * size > MAX_STATES:
            raise ParameterError(
                f"weight `{name}`: {size} copies of a {w.n}-state weight have {w.n * size} "
                f"states, more than the budget of {MAX_STATES}"
            )
        return block_diagonal([w] * size, name)
    wrong = {
        "square": (w.inputs, w.outputs) != (size, size),
        "inputs": w.inputs != size,
        "outputs": w.outputs != size,
    }
    if side not in wrong:
        raise ParameterError(f"`side` must be 'square', 'inputs' or 'outputs', got {side!r}")
    if wrong[side]:
        want = {
            "square": f"{size} x {size}",
            "inputs": f"p x {size} ({size} inputs)",
            "outputs": f"{size} x m ({size} outputs)",
        }[side]
        raise ShapeError(
            f"weight `{name}` is {w.outputs} x {w.inputs} (outputs x inputs), expected {want}"
        )
    return w


def _size(size, name: str) -> int:
    """``size`` as an int in ``1..MAX_CHANNELS`` (:class:`ParameterError` naming the weight)."""
    if isinstance(size, bool) or not isinstance(size, int | np.integer):
        raise ParameterError(f"weight `{name}`: `size` must be an integer >= 1, got {size!r}")
    if not 1 <= size <= MAX_CHANNELS:
        raise ParameterError(
            f"weight `{name}`: `size` = {size} must lie in 1..{MAX_CHANNELS} (the channel budget)"
        )
    return int(size)


def _is_matrix(value) -> bool:
    if isinstance(value, np.ndarray):
        return True
    try:
        return isinstance(value, list) and np.asarray(value, dtype=float).ndim == 2
    except (TypeError, ValueError):
        return False


def _is_channel_list(value) -> bool:
    return (
        isinstance(value, (list, tuple))
        and len(value) > 0
        and not _is_tf_pair(value)
        and not _is_matrix(value)
    )


def _is_tf_pair(value) -> bool:
    if not (isinstance(value, tuple) and len(value) == 2):
        return False
    return all(np.ndim(v) == 1 for v in value)


def _single(value, name: str) -> Weight:
    if isinstance(value, Weight):
        return value.renamed(name)
    _refuse_discrete(value, name)
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool):
        return Weight.static([[float(value)]], name)
    if _is_matrix(value):
        return Weight.static(value, name)
    if _is_tf_pair(value):
        return _from_tf(value[0], value[1], name)
    if isinstance(value, scipy.signal.lti):
        ss = value.to_ss()
        return Weight(ss.A, ss.B, ss.C, ss.D, name)
    if all(hasattr(value, key) for key in "ABCD"):
        return Weight(value.A, value.B, value.C, value.D, name)
    if hasattr(value, "num") and hasattr(value, "den"):
        return _from_control_tf(value, name)
    raise InputError(
        f"weight `{name}`: cannot use a {type(value).__name__}; give a number, a matrix, a "
        f"(num, den) pair, a scipy.signal.lti, a python-control system or a Weight"
    )


def _refuse_discrete(value, name: str) -> None:
    if isinstance(value, scipy.signal.dlti):
        raise ParameterError(
            f"weight `{name}` is discrete-time (dt = {value.dt}); the plant is continuous: "
            f"give a continuous-time weight"
        )
    dt = getattr(value, "dt", None)
    if dt not in (None, 0) and not isinstance(value, scipy.signal.lti):
        raise ParameterError(
            f"weight `{name}` is discrete-time (dt = {dt}); the plant is continuous: give a "
            f"continuous-time weight"
        )


def _from_control_tf(value, name: str) -> Weight:
    num, den = value.num, value.den
    rows, cols = len(num), len(num[0])
    blocks = [
        [_from_tf(num[i][j], den[i][j], f"{name}[{i},{j}]") for j in range(cols)]
        for i in range(rows)
    ]
    if rows == cols == 1:
        return blocks[0][0].renamed(name)
    raise InputError(
        f"weight `{name}`: a {rows} x {cols} python-control TransferFunction; give its "
        f"StateSpace (control.ss) or one SISO weight per channel"
    )


def _coefficients(name: str, value) -> np.ndarray:
    """Real polynomial coefficients, highest power first (complex ones are an InputError)."""
    array = real_array(name, value)
    if array.ndim > 1:
        raise InputError(f"`{name}` must be a 1-D list of coefficients, got shape {array.shape}")
    return np.trim_zeros(np.atleast_1d(array.astype(np.float64)), "f")


def _from_tf(num, den, name: str) -> Weight:
    num = _coefficients(f"{name} numerator", num)
    den = _coefficients(f"{name} denominator", den)
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
        raise ParameterError(f"weight `{name}` has a non-finite coefficient")
    if den.size == 0:
        raise ParameterError(f"weight `{name}` has a zero denominator")
    if num.size > den.size:
        raise ParameterError(
            f"weight `{name}` is improper: numerator degree {num.size - 1} > denominator "
            f"degree {den.size - 1} (its gain grows without bound with frequency)"
        )
    if num.size == 0:
        num = np.zeros(1)
    a, b, c, d = scipy.signal.tf2ss(num, den)
    return Weight(a, b, c, d, name)


def _positive(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"`{name}` must be a number, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(f"`{name}` must be finite and > 0, got {value!r}")
    return float(value)


def _shelves(what: str, name: str, dc: float, hf: float) -> None:
    """:class:`ParameterError` when both shelves are set and further apart than
    :data:`MAX_SHELF_RATIO` (the smaller one would be lost to rounding)."""
    if hf > 0 and max(dc, hf) / min(dc, hf) > MAX_SHELF_RATIO:
        raise ParameterError(
            f"{what} `{name}`: dc = {dc:g} and hf = {hf:g} are {max(dc, hf) / min(dc, hf):.3g} "
            f"apart, more than {MAX_SHELF_RATIO:g}: the smaller gain would be lost to rounding "
            "in any realisation"
        )


def makeweight(
    dc: float,
    crossover: float,
    hf: float,
    *,
    magnitude: float = 1.0,
    order: int = 1,
    name: str = "W",
) -> Weight:
    """MATLAB's ``makeweight``: a weight with gain ``dc`` at 0, ``hf`` at ∞ and
    ``|W(j·crossover)| = magnitude``.

    ``order = n`` gives ``W(s) = ((h s + a g)/(s + a))ⁿ`` with ``g = dc^{1/n}``,
    ``h = hf^{1/n}``, ``m = magnitude^{1/n}`` and ``a = ω_c √((m² − h²)/(g² − m²))`` (the
    first-order factor that passes ``m`` at ``ω_c``), computed as
    ``ω_c √((m − h)/(g − m)) √((m + h)/(g + m))`` so that no square overflows. ``dc >
    magnitude > hf`` is a low-pass shape (e.g. a weight on the fault-estimation error),
    ``dc < magnitude < hf`` a high-pass one (e.g. an effort weight).

    Parameters
    ----------
    dc, hf
        Gains at zero and infinite frequency (> 0, different).
    crossover
        Frequency ω_c (rad/s, > 0) where the gain is ``magnitude`` (default 1, MATLAB's
        crossover).
    order
        ``1..MAX_ORDER``: the number of identical first-order factors.

    Raises
    ------
    ParameterError
        A gain or the frequency is not a positive finite number, ``magnitude`` does not lie
        strictly between ``dc`` and ``hf``, the two are further apart than
        :data:`MAX_SHELF_RATIO`, ``order`` is not an integer in ``1..MAX_ORDER``,
        or the pole ``a`` leaves float64's range (gains too far apart for the crossover) or
        falls within rounding of ``s = 0`` (an integrator: not a stable weight).
    """
    g0, wc, h0 = _positive("dc", dc), _positive("crossover", crossover), _positive("hf", hf)
    m0 = _positive("magnitude", magnitude)
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)):
        raise ParameterError(f"`order` must be an integer in 1..{MAX_ORDER}, got {order!r}")
    if not 1 <= order <= MAX_ORDER:
        raise ParameterError(f"`order` must be an integer in 1..{MAX_ORDER}, got {order!r}")
    if not (min(g0, h0) < m0 < max(g0, h0)):
        raise ParameterError(
            f"makeweight `{name}`: `magnitude` {m0:g} must lie strictly between dc = {g0:g} "
            f"and hf = {h0:g}"
        )
    _shelves("makeweight", name, g0, h0)
    g, h, m = g0 ** (1 / order), h0 ** (1 / order), m0 ** (1 / order)
    a = wc * math.sqrt((m - h) / (g - m)) * math.sqrt((m + h) / (g + m))
    if not (math.isfinite(a) and a > STABILITY_TOL):
        raise ParameterError(
            f"makeweight `{name}`: dc = {g0:g}, hf = {h0:g}, magnitude {m0:g} at {wc:g} rad/s "
            f"put the pole at {a:g} rad/s, beyond float64's range or within {STABILITY_TOL:g} "
            "rad/s of s = 0 (an integrator, not a stable weight): bring the gains closer "
            "together or the magnitude away from a shelf"
        )
    # (h s + a g)/(s + a)
    factor = Weight(np.array([[-a]]), np.array([[a]]), np.array([[g - h]]), np.array([[h]]), name)
    return series([factor] * int(order), name)


def first_order(dc: float, corner: float, hf: float = 0.0, *, name: str = "W") -> Weight:
    """``W(s) = (hf·s + dc·ω)/(s + ω)``: gain ``dc`` below the corner ``ω`` (rad/s), ``hf``
    above (``hf = 0``: a first-order low-pass), realised as ``A = −ω, B = ω, C = dc − hf,
    D = hf`` (no product of two inputs). Raises ``ParameterError`` for ``dc <= 0``,
    ``corner <= 0``, ``hf < 0`` or shelves further apart than :data:`MAX_SHELF_RATIO`."""
    g, w = _positive("dc", dc), _positive("corner", corner)
    h = 0.0 if hf == 0 else _positive("hf", hf)
    _shelves("first_order", name, g, h)
    return Weight(np.array([[-w]]), np.array([[w]]), np.array([[g - h]]), np.array([[h]]), name)


def second_order(
    dc: float, corner: float, damping: float = 1 / math.sqrt(2), hf: float = 0.0, *, name: str = "W"
) -> Weight:
    """``W(s) = (hf s² + 2ζω√(dc·hf) s + dc ω²)/(s² + 2ζω s + ω²)``: gain ``dc`` below the
    corner ``ω`` (rad/s), ``hf`` above, a second-order roll-off (``hf = 0``: a second-order
    low-pass; ``ζ = 1/√2``: Butterworth).

    Realised with the states scaled by ``ω`` (``A = [[0, ω], [−ω, −2ζω]]``, ``B = [0; ω]``,
    ``C = [dc − hf, 2ζ(√(dc·hf) − hf)]``, ``D = hf``), so no entry is a square of ``ω``.
    Raises ``ParameterError`` for a non-positive ``dc``, ``corner`` or ``damping``, ``hf <
    0``, shelves further apart than :data:`MAX_SHELF_RATIO`, or a realisation outside
    float64's range (``2ζω`` overflows).
    """
    g, w, z = _positive("dc", dc), _positive("corner", corner), _positive("damping", damping)
    h = 0.0 if hf == 0 else _positive("hf", hf)
    _shelves("second_order", name, g, h)
    a = [[0.0, w], [-w, -2.0 * z * w]]
    c = [[g - h, 2.0 * z * (math.sqrt(g) * math.sqrt(h) - h)]]
    if not all(math.isfinite(v) for v in (a[1][1], c[0][0], c[0][1])):
        raise ParameterError(
            f"second_order `{name}`: corner {w:g} rad/s with damping {z:g} gives 2ζω = "
            f"{2.0 * z * w:g}, outside float64's range"
        )
    return Weight(np.array(a), np.array([[0.0], [w]]), np.array(c), np.array([[h]]), name)


def series(weights: Sequence[Weight], name: str) -> Weight:
    """``W_k ⋯ W_2 W_1``: the signal passes ``weights[0]`` first."""
    out = weights[0]
    for w in weights[1:]:
        if w.inputs != out.outputs:
            raise ShapeError(
                f"series `{name}`: {w.name} has {w.inputs} inputs, {out.name} gives "
                f"{out.outputs} outputs"
            )
        out = Weight(
            np.block([[out.A, np.zeros((out.n, w.n))], [w.B @ out.C, w.A]]),
            np.vstack([out.B, w.B @ out.D]),
            np.hstack([w.D @ out.C, w.C]),
            w.D @ out.D,
            name,
        )
    return out.renamed(name)
