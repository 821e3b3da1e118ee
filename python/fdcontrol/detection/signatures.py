"""From the alarms of a residual bank to the fault: the signature decision.

Every residual of the bank has its own CUSUM (:class:`fdcontrol.runtime.Cusum`, thresholds
calibrated by :func:`fdcontrol.detection.calibration.calibrate_threshold`). After the first
alarm at or after the monitoring start, the *signature* is the set of residuals that alarm
within ``window`` samples of it (the first included); it is matched to the columns of the
bank's structure matrix (Gertler, *Fault Detection and Diagnosis in Engineering Systems*,
1998, ch. 6; Varga 2017, §3.5): the fault whose column equals the signature, or, when none
does, the columns at the smallest Hamming distance. Faults with equal columns are not
isolable by this bank: they are returned together (a group), never one of them by chance.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from fdcontrol.errors import ParameterError, ShapeError


@dataclass(frozen=True)
class Attribution:
    """The decision for one run.

    ``signature``: per residual, alarmed in the window; ``first_sample`` the first alarm
    (``None``: no alarm, nothing attributed); ``candidates`` the fault indices at the smallest
    distance ``distance`` (one fault: attributed; several: a group or a tie).
    """

    signature: tuple[bool, ...]
    first_sample: int | None
    candidates: tuple[int, ...]
    distance: int | None

    @property
    def fault(self) -> int | None:
        """The attributed fault, or ``None`` (no alarm, a tie or a non-isolable group)."""
        return self.candidates[0] if len(self.candidates) == 1 else None


def alarm_signature(
    alarms: Iterable[tuple[int, int]],
    channels: Sequence[int],
    *,
    start: int,
    window: int,
) -> tuple[tuple[bool, ...], int | None]:
    """Which of ``channels`` alarm within ``window`` samples of the first alarm of any of them
    at or after sample ``start``; ``alarms`` are ``(sample, channel)`` pairs in sample order.

    Returns the signature (one bool per entry of ``channels``) and the first alarm's sample.
    """
    if isinstance(window, bool) or not isinstance(window, int | np.integer) or window < 0:
        raise ParameterError(f"`window` must be an integer >= 0 samples, got {window!r}")
    index = {int(c): i for i, c in enumerate(channels)}
    signature = [False] * len(index)
    first = None
    for sample, channel in alarms:
        if sample < start or int(channel) not in index:
            continue
        if first is None:
            first = int(sample)
        if sample > first + window:
            break
        signature[index[int(channel)]] = True
    return tuple(signature), first


def attribute(signature: Sequence[bool], structure: np.ndarray, first: int | None) -> Attribution:
    """Match ``signature`` to the columns of ``structure`` (``nr x nf``, 0/1)."""
    s = np.asarray(structure, dtype=int)
    sig = np.asarray(signature, dtype=int)
    if s.ndim != 2 or sig.shape != (s.shape[0],):
        raise ShapeError(
            f"`signature` has {sig.size} entries and `structure` shape {s.shape}: expected one "
            "entry per residual row"
        )
    if first is None:
        return Attribution(tuple(bool(v) for v in sig), None, (), None)
    distance = np.sum(s != sig[:, None], axis=0)
    best = int(distance.min())
    return Attribution(
        tuple(bool(v) for v in sig),
        first,
        tuple(int(j) for j in np.flatnonzero(distance == best)),
        best,
    )


def groups_of(structure: np.ndarray) -> list[tuple[int, ...]]:
    """Faults with equal columns of ``structure`` (not isolable by it), in column order."""
    s = np.asarray(structure, dtype=int)
    out: dict[tuple[int, ...], list[int]] = {}
    for j in range(s.shape[1]):
        out.setdefault(tuple(s[:, j]), []).append(j)
    return [tuple(v) for v in out.values()]
