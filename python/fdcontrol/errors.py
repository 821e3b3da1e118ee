"""Exceptions raised by fdcontrol.

Every error a user can cause is a subclass of :class:`FdcontrolError`. Those caused by a bad
argument are also :class:`ValueError`, so ``except ValueError`` catches them. The Rust runtime
(``fdcontrol._core``) raises these same classes.
"""

from __future__ import annotations


class FdcontrolError(Exception):
    """Base class of every fdcontrol error."""


class InputError(FdcontrolError, ValueError):
    """An argument is unusable; the message names it and says what was expected."""


class ShapeError(InputError):
    """A matrix or array has the wrong shape (the message gives found and expected shapes)."""


class NonFiniteError(InputError):
    """A matrix or sample holds NaN or an infinity (the message gives its position)."""


class ParameterError(InputError):
    """A scalar parameter is outside its domain, e.g. a sample time ``dt <= 0``."""


class SingularMatrixError(InputError):
    """A matrix that must be inverted is singular to working precision."""


class SynthesisError(FdcontrolError, RuntimeError):
    """The LMI synthesis failed or was infeasible (the message carries the solver status).

    Raised by :func:`fdcontrol.synthesize` after its recovery sequence, the error's
    ``attempts`` attribute lists every solve tried (:class:`fdcontrol.synthesis.recovery.Attempt`),
    and the message says what each attempt was and why it failed.
    """

    attempts: tuple = ()


class InfeasibleError(SynthesisError):
    """The solver returned a certificate that LMI (12) has no solution at the asked γ."""


class ControllerFileError(FdcontrolError, ValueError):
    """A controller file is malformed or of an unsupported format version."""


class TimebaseError(InputError):
    """A discrete-time system was given where a continuous-time one is needed, or the reverse
    (the message gives the system's sample time): a python-control or scipy system, a
    discrete :class:`~fdcontrol.Plant` (``dt`` set) where continuous time is assumed, or a
    controller sampled at another rate."""


class NumericalError(FdcontrolError, ArithmeticError):
    """A computation left the range of float64 (an overflow, e.g. matrix entries near 1e160
    whose squares exceed 1.8e308); the message names the routine and the argument."""


class FleetLogError(InputError):
    """A fleet's logs do not follow their layout or schema (``docs/fleet.md``): the message
    names the folder, file or column."""


class ReplayError(FdcontrolError):
    """A replay stopped: the message is ``fdcontrol-replay``'s (what it prints after
    ``error:``, naming the input, line and column), ``status`` its exit status (2 bad input: a
    row, a time step, the controller at the data's sample time; 1 I/O)."""

    status: int = 2


class MissingDependencyError(FdcontrolError, ImportError):
    """An optional dependency is not installed; the message gives the ``pip install`` command
    (e.g. python-control: ``pip install 'fdcontrol[control]'``)."""


class StoreWarning(UserWarning):
    """A line of a result store (:class:`fdcontrol.sweep.ResultStore`) is unusable: it was
    skipped and its task runs again (the message names the file, the line and the fault)."""
