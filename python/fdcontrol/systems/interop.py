"""The plant (1)-(3) and the closed loop (9) as named state-space systems, in and out.

:func:`plant_fields` splits a ``control.StateSpace`` / ``scipy.signal.StateSpace`` into the
matrices of :class:`~fdcontrol.systems.plant.Plant` by the signals the caller names as ``u, d,
f`` (inputs) and ``y, z`` (outputs); :func:`plant_system` and :func:`closed_loop_system` give
the ``(A, B, C, D)`` and names that :mod:`fdcontrol._statespace` exports. The classes' methods
(``Plant.from_statespace``, ``to_control``, ``save_mat``) are thin calls to these.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from fdcontrol._arrays import select
from fdcontrol._statespace import Signals, StateSpaceData, default_names, read_statespace
from fdcontrol.errors import InputError, TimebaseError
from fdcontrol.systems.plant_types import NamedPlant, PlantLabels, PlantMatrices

#: Input groups of the plant, eq. (1): control, disturbance, fault.
INPUT_GROUPS = ("u", "d", "f")
#: Output groups of the plant: measurements (3) and regulated outputs (2).
OUTPUT_GROUPS = ("y", "z")


def plant_fields(
    system: object,
    inputs: Mapping[str, object],
    outputs: Mapping[str, object],
    name: str | None = None,
) -> dict[str, Any]:
    """Keyword arguments of :class:`~fdcontrol.systems.plant.Plant` for ``system``.

    Parameters
    ----------
    system
        A ``control.StateSpace`` or ``scipy.signal.StateSpace``, continuous or discrete (a
        discrete one gives a discrete plant with its sample time ``dt``).
    inputs
        ``{"u": ..., "d": ..., "f": ...}``: which inputs are controls, disturbances and
        faults, each a name or 0-based index or a sequence of them (names only for
        python-control; scipy systems have none). Every input must be in exactly one group;
        a group left out is empty.
    outputs
        ``{"y": ..., "z": ...}``: which outputs are measurements and regulated outputs. An
        output may be in both; outputs in neither are dropped.
    name
        Name of the plant; default the system's name (python-control) or ``"plant"``.

    Raises
    ------
    TimebaseError
        ``system`` is discrete-time of unspecified period (python-control's ``dt = True``):
        the plant needs its sample time.
    InputError
        Not a state-space system (a transfer function: the message gives the conversion),
        an unknown group, name or index, an input in no group or in two, or a fault that
        reaches a regulated output directly (eq. (2) has no fault term).
    """
    data = read_statespace(system, "sys")
    if data.dt is True:
        raise TimebaseError(
            "`sys` is a discrete-time system of unspecified sample time (dt = True); the "
            "discrete plant needs its sample time: build the system with dt in seconds, e.g. "
            "control.ss(A, B, C, D, 0.001)"
        )
    cols = _groups("inputs", inputs, INPUT_GROUPS, data.inputs, data.B.shape[1], data.source)
    rows = _groups("outputs", outputs, OUTPUT_GROUPS, data.outputs, data.C.shape[0], data.source)
    _check_partition(cols, data.inputs, data.B.shape[1])
    dzf = data.D[np.ix_(rows["z"], cols["f"])]
    if np.any(dzf != 0):
        raise InputError(
            "the faults reach the regulated outputs z directly (D[z, f] != 0, largest "
            f"{np.max(np.abs(dzf)):.3g}); eq. (2) has no fault term: z = Cz x + Dzd d + Dz u"
        )
    return {
        **_matrices(data, cols, rows),
        **_names(data, cols, rows),
        "name": name if name is not None else (data.name or "plant"),
        "dt": None if data.dt is None else float(data.dt),
    }


def _groups(
    what: str,
    given: Mapping[str, object],
    allowed: tuple[str, ...],
    names: tuple[str, ...] | None,
    count: int,
    source: str,
) -> dict[str, list[int]]:
    """Group -> 0-based indices of the selected signals."""
    if not isinstance(given, Mapping):
        raise InputError(f"`{what}` must be a dict with keys among {list(allowed)}; got {given!r}")
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        raise InputError(f"`{what}`: unknown group(s) {unknown}; the groups are {list(allowed)}")
    out = {}
    for group in allowed:
        selection = given.get(group, ())
        if names is None:
            _refuse_names(f"{what}[{group!r}]", selection, source)
        known = names if names is not None else tuple(str(i) for i in range(count))
        out[group] = select(f"{what}[{group!r}]", selection, known, allow_empty=True)
    return out


def _refuse_names(what: str, selection: object, source: str) -> None:
    items = [selection] if isinstance(selection, str) else selection
    if isinstance(items, list | tuple) and any(isinstance(item, str) for item in items):
        raise InputError(f"`{what}`: a {source} has no signal names; select by 0-based index")


def _check_partition(cols: dict[str, list[int]], names, count: int) -> None:
    """Every input in exactly one of u, d, f."""
    label = (lambda i: repr(names[i])) if names is not None else str
    seen: dict[int, str] = {}
    for group, index in cols.items():
        for i in index:
            if i in seen:
                raise InputError(
                    f"input {label(i)} is in both inputs[{seen[i]!r}] and inputs[{group!r}]"
                )
            seen[i] = group
    missing = [label(i) for i in range(count) if i not in seen]
    if missing:
        raise InputError(
            f"inputs {', '.join(missing)} are in none of u, d, f; every input must be "
            "assigned (an input left out would silently be taken as zero)"
        )


def _matrices(data: StateSpaceData, cols, rows) -> dict[str, np.ndarray]:
    u, d, f, y, z = cols["u"], cols["d"], cols["f"], rows["y"], rows["z"]
    return {
        "A": data.A,
        "B": data.B[:, u],
        "Bd": data.B[:, d],
        "Bf": data.B[:, f],
        "C": data.C[y],
        "D": data.D[np.ix_(y, u)],
        "Dd": data.D[np.ix_(y, d)],
        "Df": data.D[np.ix_(y, f)],
        "Cz": data.C[z],
        "Dz": data.D[np.ix_(z, u)],
        "Dzd": data.D[np.ix_(z, d)],
    }


def _names(data: StateSpaceData, cols, rows) -> dict[str, object]:
    if data.inputs is None or data.outputs is None:
        return {}
    pick = {
        "input_names": (data.inputs, cols["u"]),
        "disturbance_names": (data.inputs, cols["d"]),
        "fault_names": (data.inputs, cols["f"]),
        "output_names": (data.outputs, rows["y"]),
        "regulated_names": (data.outputs, rows["z"]),
    }
    fields: dict[str, object] = {
        key: tuple(src[i] for i in idx) for key, (src, idx) in pick.items()
    }
    fields["state_names"] = data.states
    return fields


def _ranges(*sizes: int) -> list[tuple[int, ...]]:
    """Consecutive index ranges of the given sizes."""
    starts = np.cumsum((0, *sizes))
    return [tuple(range(starts[i], starts[i + 1])) for i in range(len(sizes))]


def plant_system(plant: NamedPlant) -> tuple[tuple[np.ndarray, ...], Signals]:
    """``(A, [B Bd Bf], [C; Cz], [[D Dd Df]; [Dz Dzd 0]])`` of a plant and its names.

    Inputs ``[u; d; f]``, outputs ``[y; z]``, with the groups ``u, d, f`` and ``y, z``.
    """
    p = plant
    nu, nd, nf = p.B.shape[1], p.Bd.shape[1], p.Bf.shape[1]
    ny, nz = p.C.shape[0], p.Cz.shape[0]
    b = np.hstack([p.B, p.Bd, p.Bf])
    c = np.vstack([p.C, p.Cz])
    d = np.block([[p.D, p.Dd, p.Df], [p.Dz, p.Dzd, np.zeros((nz, nf))]])
    u, dist, f = _ranges(nu, nd, nf)
    y, z = _ranges(ny, nz)
    signals = Signals(
        inputs=p.input_names + p.disturbance_names + p.fault_names,
        outputs=p.output_names + p.regulated_names,
        states=p.state_names,
        input_groups={"u": u, "d": dist, "f": f},
        output_groups={"y": y, "z": z},
    )
    return (p.A, b, c, d), signals


def closed_loop_signals(plant: PlantMatrices, n_controller: int) -> dict[str, tuple[str, ...]]:
    """Names of the closed loop (9) of ``plant``: inputs ``[d; f]``, outputs ``[z; e]`` with
    ``e_<fault> = r - f``, states ``[x; xhat]``; defaults ``d1.., f1.., z1.., x1..`` for a
    plant without names (one that is not :class:`~fdcontrol.systems.plant_types.PlantLabels`,
    such as a :class:`~fdcontrol.synthesis.problem.Problem`)."""
    nd, nf, nz, n = plant.Bd.shape[1], plant.Bf.shape[1], plant.Cz.shape[0], plant.A.shape[0]
    if isinstance(plant, PlantLabels):
        states, disturbances = plant.state_names, plant.disturbance_names
        faults, regulated = plant.fault_names, plant.regulated_names
    else:
        states, disturbances = default_names("x", n), default_names("d", nd)
        faults, regulated = default_names("f", nf), default_names("z", nz)
    return {
        "input_names": tuple(disturbances) + tuple(faults),
        "output_names": tuple(regulated) + tuple(f"e_{name}" for name in faults),
        "state_names": tuple(states) + default_names("xhat", n_controller),
    }


def closed_loop_system(loop) -> tuple[tuple[np.ndarray, ...], Signals]:
    """``(A, B, C, D)`` of a :class:`~fdcontrol.systems.closed_loop.ClosedLoop` and its names,
    with the groups ``d, f`` (inputs) and ``z, e`` (outputs)."""
    d, f = _ranges(loop.nd, loop.nf)
    z, e = _ranges(loop.nz, loop.C.shape[0] - loop.nz)
    signals = Signals(
        inputs=loop.input_names or default_names("d", loop.nd) + default_names("f", loop.nf),
        outputs=loop.output_names or default_names("z", loop.nz) + default_names("e", len(e)),
        states=loop.state_names or default_names("x", loop.A.shape[0]),
        input_groups={"d": d, "f": f},
        output_groups={"z": z, "e": e},
    )
    return (loop.A, loop.B, loop.C, loop.D), signals
