"""The CUSUM residual evaluator from Python, run by the Rust core (``fdcontrol._core``).

Per residual channel ``i`` with ``s = (r - mu0) / sigma``: ``g+ = max(0, g+ + s - k)``,
``g- = max(0, g- - s - k)``, alarm when a statistic exceeds ``h``. :meth:`Cusum.run` takes a
whole ``(N, nr)`` array and runs without the GIL; state carries over between calls.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from fdcontrol import _core
from fdcontrol._arrays import as_float_array
from fdcontrol.errors import InputError, ParameterError, ShapeError


class Alarm(NamedTuple):
    """One CUSUM alarm."""

    #: Sample index at which the statistic exceeded ``h`` (counted since construction or the
    #: last :meth:`Cusum.reset`).
    sample: int
    #: Residual channel.
    channel: int
    #: ``"up"`` (``g+``: the residual drifted above ``mu0``) or ``"down"`` (``g-``).
    direction: str
    #: Page's change-point estimate: the last sample at which that statistic was zero (the
    #: change began right after it); ``None`` when it has not been zero since monitoring
    #: started or since its last reset to a non-zero head start.
    onset: int | None
    #: Value of the statistic at the alarm (``> h``, in units of ``sigma``).
    statistic: float


@dataclass(frozen=True)
class CusumResult:
    """Output of :meth:`Cusum.run` over ``N`` samples."""

    #: ``g+`` after each sample, shape ``(N, nr)`` (at an alarm sample: the exceeding value).
    g_pos: np.ndarray
    #: ``g-`` after each sample, shape ``(N, nr)``.
    g_neg: np.ndarray
    #: The alarms in sample order (within a sample: channel order, "up" before "down").
    alarms: list[Alarm]
    #: Index of the first row's sample (samples seen before this call).
    first_sample: int


_CUSUM_SETTINGS = ("k", "h", "mu0", "sigma", "head_start")


class Cusum:
    """Two-sided Page CUSUM on every residual channel, run by the Rust core.

    For channel ``i`` and the standardised residual ``s = (r - mu0) / sigma``::

        g+[t] = max(0, g+[t-1] + s[t] - k)
        g-[t] = max(0, g-[t-1] - s[t] - k)

    both starting at ``head_start``; an alarm is raised when a statistic exceeds ``h``.

    Parameters
    ----------
    k : float or sequence of float
        Drift (reference value) ``>= 0``, in units of ``sigma`` (typically half the fault size
        to detect).
    h : float or sequence of float
        Threshold ``> 0``, in units of ``sigma``.
    mu0 : float or sequence of float
        Fault-free mean of the residual, in the residual's units.
    sigma : float or sequence of float
        Fault-free standard deviation ``> 0``, in the residual's units.
    reset : bool
        True: after an alarm that statistic restarts from ``head_start`` (every exceedance is
        an alarm). False: statistics run on, one alarm per upward crossing of ``h``.
    head_start : float or sequence of float
        Start value of both statistics, ``0 <= head_start < h`` (``h/2`` for a fast initial
        response).
    nr : int, optional
        Number of residual channels. A scalar setting applies to every channel, a sequence
        gives one value per channel; the number of channels is fixed by ``nr``, else by the
        sequences, else by the first :meth:`run` or :meth:`update` (the width of ``r``).

    One object may be used from several threads: calls run one after another, each one whole
    (the runtime holds a lock for each call and releases the GIL while it waits), and sample
    numbers continue across the calls of every thread.

    Raises
    ------
    ParameterError
        A setting is outside its domain (named with its channel, e.g. ``k[0]``), or ``nr``
        is not a positive integer.
    ShapeError
        Per-channel sequences of different lengths, or a length other than ``nr``.
    InputError
        ``reset`` is not a bool, or a setting is not numeric.
    """

    def __init__(
        self,
        k: npt.ArrayLike,
        h: npt.ArrayLike,
        mu0: npt.ArrayLike = 0.0,
        sigma: npt.ArrayLike = 1.0,
        reset: bool = True,
        head_start: npt.ArrayLike = 0.0,
        *,
        nr: int | None = None,
    ) -> None:
        if not isinstance(reset, bool | np.bool_):
            raise InputError(f"`reset` must be True or False; got {type(reset).__name__}")
        if nr is not None and (
            isinstance(nr, bool) or not isinstance(nr, int | np.integer) or nr < 1
        ):
            raise ParameterError(f"`nr` = {nr!r} is invalid: need an integer >= 1")
        settings = {}
        for name, value in zip(_CUSUM_SETTINGS, (k, h, mu0, sigma, head_start), strict=True):
            array = as_float_array(name, value)
            if array.ndim > 1:
                raise ShapeError(
                    f"`{name}` must be a scalar or one value per channel; got shape {array.shape}"
                )
            settings[name] = array
        sized = [(name, a.shape[0]) for name, a in settings.items() if a.ndim == 1]
        if nr is not None:
            sized.insert(0, ("nr", int(nr)))
        for name, size in sized[1:]:
            if size != sized[0][1]:
                first = sized[0][0]
                raise ShapeError(
                    f"`{name}` has {size} entries, expected {sized[0][1]} (one per residual "
                    f"channel, as {'given by `nr`' if first == 'nr' else f'`{first}`'})"
                )
        self._settings = settings
        self._reset = bool(reset)
        self._first_call = threading.Lock()
        self._core: _core.Cusum | None = None
        if sized:
            source, size = sized[0]
            self._core = self._build(size, source)
        else:
            self._build(1)

    def _build(self, nr: int, source: str = "r") -> _core.Cusum:
        """A runtime CUSUM with the settings broadcast to ``nr`` channels (their number
        given by the argument ``source``: ``r``, ``nr`` or a per-channel setting)."""
        if nr < 1:
            if source != "r":
                raise ShapeError(
                    f"`{source}` has no entries; give a scalar or one value per residual "
                    "channel (the CUSUM needs at least one)"
                )
            raise ShapeError("`r` has no channels; the CUSUM needs at least one residual")
        per_channel = {
            name: np.ascontiguousarray(np.broadcast_to(value, (nr,)))
            for name, value in self._settings.items()
        }
        return _core.Cusum(**per_channel, reset=self._reset)

    def _runtime(self, r: np.ndarray, ndim: int) -> _core.Cusum:
        """A runtime CUSUM built for the width of ``r`` (the channel count is still open)."""
        if r.ndim != ndim:
            shape = "(N, nr)" if ndim == 2 else "(nr,)"
            raise ShapeError(
                f"`r` must be a {ndim}-D array of shape {shape}; got {r.ndim} dimensions"
            )
        return self._build(r.shape[-1])

    @classmethod
    def calibrated(
        cls,
        r_fault_free: npt.ArrayLike,
        k: npt.ArrayLike,
        h: npt.ArrayLike,
        *,
        reset: bool = True,
        head_start: npt.ArrayLike = 0.0,
    ) -> Cusum:
        """A CUSUM whose ``mu0`` and ``sigma`` are estimated from fault-free residuals.

        Parameters
        ----------
        r_fault_free : (N, nr) array_like
            Fault-free residuals, ``N >= 2`` samples; ``mu0`` is each channel's mean and
            ``sigma`` its sample standard deviation (divisor ``N - 1``).
        k, h, reset, head_start
            As for :class:`Cusum`; ``nr`` is the width of ``r_fault_free``.

        Raises
        ------
        ShapeError
            ``r_fault_free`` is not 2-D or has fewer than 2 samples.
        NonFiniteError
            A sample is NaN or infinite.
        ParameterError
            A channel does not vary (``sigma`` would be 0), named ``sigma[i]``.
        """
        mu0, sigma = _core.calibrate(as_float_array("r_fault_free", r_fault_free))
        return cls(k, h, mu0=mu0, sigma=sigma, reset=reset, head_start=head_start)

    def run(self, r: npt.ArrayLike) -> CusumResult:
        """Process ``N`` residual samples.

        Parameters
        ----------
        r : (N, nr) array_like
            Residuals, one sample per row, in the residuals' units. Any memory order.

        Returns
        -------
        CusumResult
            ``g_pos`` and ``g_neg`` after each sample and the alarms; sample indices continue
            from earlier calls.

        Raises
        ------
        ShapeError
            ``r`` is not of shape ``(N, nr)``, or has more than
            :data:`fdcontrol._arrays.MAX_ENTRIES` entries (checked by shape, before anything
            is read or allocated).
        NonFiniteError
            A sample is NaN or infinite (the message gives sample and channel); nothing
            changes then.
        """
        g_pos, g_neg, alarms, first = self._call(as_float_array("r", r), 2)
        return CusumResult(g_pos, g_neg, [Alarm._make(a) for a in alarms], first)

    def update(self, r: npt.ArrayLike) -> list[Alarm]:
        """Process one residual sample ``r`` of shape ``(nr,)``; returns its alarms.

        The statistics are then :attr:`g_pos` and :attr:`g_neg`. Errors as for :meth:`run`.
        """
        return [Alarm._make(a) for a in self._call(as_float_array("r", r), 1)]

    def _call(self, r: np.ndarray, ndim: int):
        """``run`` (2-D ``r``) or ``update`` (1-D) of the runtime CUSUM. While the channel
        count is open, the first call holds a lock, so that two threads cannot each fix it;
        the new runtime is kept only if that call succeeds."""
        core = self._core
        if core is None:
            with self._first_call:
                if self._core is None:
                    core = self._runtime(r, ndim)
                    out = core.run(r) if ndim == 2 else core.update(r)
                    self._core = core
                    return out
                core = self._core
        return core.run(r) if ndim == 2 else core.update(r)

    def reset(self) -> None:
        """Restart monitoring: statistics back to the head start, no onset history, sample
        indices from 0 again (the channel count stays fixed)."""
        if self._core is not None:
            self._core.reset()

    @property
    def nr(self) -> int | None:
        """Number of residual channels, or None while it is not fixed yet."""
        return None if self._core is None else self._core.nr

    @property
    def samples(self) -> int:
        """Samples processed since construction or the last :meth:`reset`."""
        return 0 if self._core is None else self._core.samples

    @property
    def g_pos(self) -> np.ndarray | None:
        """Current ``g+`` of every channel, shape ``(nr,)`` (None before the first use when
        ``nr`` is not fixed)."""
        return None if self._core is None else self._core.g_pos

    @property
    def g_neg(self) -> np.ndarray | None:
        """Current ``g-`` of every channel, shape ``(nr,)`` (as :attr:`g_pos`)."""
        return None if self._core is None else self._core.g_neg

    def _setting(self, name: str) -> np.ndarray:
        if self._core is None:
            return self._settings[name].copy()
        return getattr(self._core, name)

    @property
    def k(self) -> np.ndarray:
        """Drift per channel, shape ``(nr,)`` (0-d, to be broadcast, while ``nr`` is open)."""
        return self._setting("k")

    @property
    def h(self) -> np.ndarray:
        """Threshold per channel (shapes as :attr:`k`)."""
        return self._setting("h")

    @property
    def mu0(self) -> np.ndarray:
        """Fault-free mean per channel (shapes as :attr:`k`)."""
        return self._setting("mu0")

    @property
    def sigma(self) -> np.ndarray:
        """Fault-free standard deviation per channel (shapes as :attr:`k`)."""
        return self._setting("sigma")

    @property
    def head_start(self) -> np.ndarray:
        """Head start per channel (shapes as :attr:`k`)."""
        return self._setting("head_start")

    @property
    def reset_after_alarm(self) -> bool:
        """The ``reset`` setting: True when a statistic restarts after its alarm."""
        return self._reset

    def __repr__(self) -> str:
        return f"Cusum(nr={self.nr}, reset={self._reset}, samples={self.samples})"
