"""Sweeps: many independent design tasks on Dask, with results kept as they arrive.

A sweep is one pure function ``fn`` and a list of :class:`SweepTask` (its arguments and a
JSON label for the table). :func:`run_sweep` runs every task whose result is not yet in the
:class:`ResultStore`, on Dask (``dask.distributed``): an embedded ``LocalCluster`` sized to
the machine, a scheduler address ``tcp://host:port`` of an existing cluster, a
``distributed.Client`` the caller made, or in-process (``"serial"``). The same function serves
any grid (sensor subsets, pole regions, weights, operating points): the caller builds the
tasks, the sweep runs them.

Rules that make a sweep repeatable and resumable:

- ``fn`` must be importable (a module-level function) and pure: its arguments in, a
  JSON-serialisable summary out. The summary is passed through JSON on the worker, so a value
  read back from the store equals the one computed.
- A task is keyed by a content hash of ``fn``'s qualified name and its arguments
  (:func:`content_key`: arrays by dtype, shape and bytes; dataclasses by their fields), so the
  same design is recognised in a later run whatever its label or position.
- Each result is appended to the store (JSON lines, flushed and fsync'ed) the moment it
  arrives; after an interruption only the missing tasks run again. Every line is validated
  when read (UTF-8, JSON, the type of every field, finite non-negative ``seconds``, and the
  ``value`` by the store's ``check_value``): a line cut short by the interruption, or
  corrupted in any other way, is skipped with a :class:`~fdcontrol.errors.StoreWarning`
  naming the line and what is wrong, and its task runs again.
- A task that raises is a result with ``ok = False`` and ``error = "Type: message"``; the
  others go on. A worker that dies is reported the same way.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import time
import traceback
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fdcontrol._cpus import usable_cpus
from fdcontrol.errors import InputError, ParameterError, StoreWarning

#: Scheduler address schemes accepted by :func:`run_sweep` (those of ``distributed.comm``).
SCHEMES = ("tcp://", "tls://", "inproc://", "ucx://", "ws://", "wss://")
#: Seconds to wait for an existing scheduler to answer before giving up.
CONNECT_TIMEOUT = 10.0
#: Version of the store's line format (a line of another version is not reused).
STORE_FORMAT = 1


@dataclass(frozen=True)
class SweepTask:
    """One task of a sweep: the arguments of the sweep's function and a label for the table.

    ``label`` is a JSON-serialisable mapping (e.g. ``{"sensors": [...], "faults": "..."}``);
    it is not part of the task's key, so relabelling a grid never recomputes it.
    """

    args: tuple = ()
    kwargs: Mapping[str, object] = field(default_factory=dict)
    label: Mapping[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class TaskResult:
    """The outcome of one task.

    Attributes
    ----------
    key
        Content hash of the task (:func:`content_key`).
    label
        The task's label.
    ok
        ``fn`` returned; ``value`` holds its summary.
    value
        The JSON-serialisable summary ``fn`` returned (``None`` when it raised).
    error
        ``"Type: message"`` of the exception (``None`` when ``ok``).
    seconds
        Wall time of ``fn`` on its worker (s).
    cached
        Read from the store rather than computed in this run.
    """

    key: str
    label: dict
    ok: bool
    value: object
    error: str | None
    seconds: float
    cached: bool = False

    def record(self) -> dict:
        """The JSON line stored for this result."""
        return {
            "format": STORE_FORMAT,
            "key": self.key,
            "label": self.label,
            "ok": self.ok,
            "value": self.value,
            "error": self.error,
            "seconds": self.seconds,
        }


# ------------------------------------------------------------------------- content keys


def content_key(fn: Callable, args: Sequence = (), kwargs: Mapping | None = None) -> str:
    """SHA-256 (hex) of ``fn``'s qualified name and the content of its arguments.

    Arrays are hashed by dtype, shape and bytes, dataclasses (e.g. :class:`~fdcontrol.Plant`)
    by their class name and fields, mappings by sorted keys, floats exactly (``repr``).

    Raises
    ------
    InputError
        An argument of a type that has no canonical content (e.g. an open file).
    """
    h = hashlib.sha256()
    h.update(_function_name(fn).encode())
    _feed(h, tuple(args))
    _feed(h, dict(kwargs or {}))
    return h.hexdigest()


def _function_name(fn: Callable) -> str:
    module = getattr(fn, "__module__", None)
    name = getattr(fn, "__qualname__", None)
    if not module or not name or "<locals>" in name or "<lambda>" in name:
        raise InputError(
            f"the sweep function must be a module-level function (importable by the workers), "
            f"got {fn!r}"
        )
    return f"{module}:{name}"


def _feed(h, obj) -> None:
    """Feed a canonical, type-tagged encoding of ``obj`` to the hash ``h``."""
    if obj is None or isinstance(obj, bool | int | str):
        h.update(f"{type(obj).__name__}:{obj!r};".encode())
    elif isinstance(obj, float | np.floating):
        h.update(f"float:{float(obj)!r};".encode())
    elif isinstance(obj, np.integer):
        h.update(f"int:{int(obj)!r};".encode())
    elif isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        h.update(f"array:{a.dtype.str}:{a.shape};".encode())
        h.update(a.tobytes())
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        h.update(f"dataclass:{type(obj).__module__}.{type(obj).__qualname__}{{".encode())
        for f in dataclasses.fields(obj):
            h.update(f"{f.name}=".encode())
            _feed(h, getattr(obj, f.name))
        h.update(b"}")
    elif isinstance(obj, Mapping):
        h.update(b"map{")
        for k in sorted(obj, key=repr):
            _feed(h, k)
            _feed(h, obj[k])
        h.update(b"}")
    elif isinstance(obj, list | tuple):
        h.update(f"seq{len(obj)}[".encode())
        for item in obj:
            _feed(h, item)
        h.update(b"]")
    else:
        raise InputError(
            f"cannot key a sweep task by an argument of type {type(obj).__name__}: use "
            "numbers, strings, arrays, dataclasses, mappings and sequences of them"
        )


# ------------------------------------------------------------------------- the store


#: Checks a stored ``value`` of a successful task: ``None`` when usable, else why not.
ValueCheck = Callable[[object], "str | None"]
#: Problems quoted in the warning of :meth:`ResultStore.load` (the rest are counted).
QUOTED_PROBLEMS = 5


class ResultStore:
    """Results of a sweep, one JSON line per finished task, in the file ``path``.

    Reading validates every line (module docstring): a line that is not UTF-8 or not JSON
    (cut short by an interruption), or whose fields have the wrong types, or whose ``value``
    ``check_value`` refuses (e.g. a norm stored as a string, or NaN), is skipped; its task
    runs again. The skipped lines are counted in :attr:`skipped_lines`, described in
    :attr:`problems` (``"line 3: ..."``), and reported by one
    :class:`~fdcontrol.errors.StoreWarning` per :meth:`load` (lines superseded by a later
    good line for the same task are not reported again).

    Parameters
    ----------
    path
        The JSON-lines file.
    check_value
        ``check_value(value)`` returns ``None`` for a usable ``value`` of a successful task,
        else a sentence saying what is wrong; default: any JSON value is usable.
    """

    def __init__(self, path: str | os.PathLike, check_value: ValueCheck | None = None):
        self.path = Path(path)
        self.check_value = check_value
        self.skipped_lines = 0
        self.problems: list[str] = []

    def load(self) -> dict[str, TaskResult]:
        """Every stored result by key (a later good line for the same key wins)."""
        found: dict[str, TaskResult] = {}
        bad: list[tuple[str | None, str]] = []
        if self.path.exists():
            with self.path.open("rb") as fh:
                for number, raw in enumerate(fh, start=1):
                    if not raw.strip():
                        continue
                    result, key, problem = _parse_line(raw, self.check_value)
                    if result is not None:
                        found[result.key] = result
                    else:
                        bad.append((key, f"line {number}: {problem}"))
        self.skipped_lines = len(bad)
        self.problems = [text for _, text in bad]
        open_problems = [text for key, text in bad if key is None or key not in found]
        if open_problems:
            quoted = "; ".join(open_problems[:QUOTED_PROBLEMS])
            more = len(open_problems) - QUOTED_PROBLEMS
            warnings.warn(
                StoreWarning(
                    f"{self.path}: skipped {len(open_problems)} unusable line(s), whose tasks "
                    f"run again: {quoted}" + (f"; and {more} more" if more > 0 else "")
                ),
                stacklevel=2,
            )
        return found

    def append(self, result: TaskResult) -> None:
        """Append one result and make it durable (flush and fsync) before returning."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        line = json.dumps(result.record(), allow_nan=True, sort_keys=True)
        with self.path.open("a", encoding="utf-8") as fh:
            fh.write(("\n" if self._cut_short() else "") + line + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def _cut_short(self) -> bool:
        """The file ends inside a line (an interrupted write): start on a new one."""
        if not self.path.exists() or self.path.stat().st_size == 0:
            return False
        with self.path.open("rb") as fh:
            fh.seek(-1, os.SEEK_END)
            return fh.read(1) != b"\n"


def _parse_line(
    raw: bytes, check_value: ValueCheck | None
) -> tuple[TaskResult | None, str | None, str | None]:
    """``(result, key, None)`` for a usable line, else ``(None, key or None, problem)``."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        return None, None, f"not UTF-8 (byte 0x{raw[exc.start]:02x} at column {exc.start + 1})"
    try:
        rec = json.loads(text)
    except ValueError:
        return None, None, "not JSON (cut short by an interruption?)"
    if not isinstance(rec, dict):
        return None, None, f"a JSON {type(rec).__name__}, not an object"
    key = rec.get("key")
    key = key if isinstance(key, str) and key else None
    problem = _record_problem(rec, check_value)
    if problem is not None:
        return None, key, problem
    result = TaskResult(
        key=rec["key"],
        label=rec["label"],
        ok=rec["ok"],
        value=rec["value"],
        error=rec["error"],
        seconds=float(rec["seconds"]),
        cached=True,
    )
    return result, key, None


def _record_problem(rec: dict, check_value: ValueCheck | None) -> str | None:
    """What is wrong with a parsed line, or ``None``."""
    fields = ("format", "key", "label", "ok", "value", "error", "seconds")
    missing = [f for f in fields if f not in rec]
    if missing:
        return f"no field {missing[0]!r}"
    if type(rec["format"]) is not int or rec["format"] != STORE_FORMAT:
        return f"format {rec['format']!r} is not this store's {STORE_FORMAT} (not reused)"
    if not isinstance(rec["key"], str) or not rec["key"]:
        return f"'key' must be a non-empty string, got {_shown(rec['key'])}"
    if not isinstance(rec["label"], dict):
        return f"'label' must be an object, got {_shown(rec['label'])}"
    ok = rec["ok"]
    if not isinstance(ok, bool):
        return f"'ok' must be true or false, got {_shown(ok)}"
    seconds = rec["seconds"]
    if isinstance(seconds, bool) or not isinstance(seconds, int | float):
        return f"'seconds' must be a number, got {_shown(seconds)}"
    if not (seconds >= 0 and math.isfinite(seconds)) and not (math.isnan(seconds) and not ok):
        return f"'seconds' must be finite and >= 0, got {seconds!r}"
    if ok:
        if rec["error"] is not None:
            return f"'error' must be null for a finished task, got {_shown(rec['error'])}"
        problem = None if check_value is None else check_value(rec["value"])
        return None if problem is None else f"'value': {problem}"
    if not isinstance(rec["error"], str):
        return f"'error' of a failed task must be a string, got {_shown(rec['error'])}"
    if rec["value"] is not None:
        return f"'value' of a failed task must be null, got {_shown(rec['value'])}"
    return None


def _shown(value: object) -> str:
    """``value`` for a message: its JSON type and a short repr."""
    text = repr(value)
    return f"{type(value).__name__} {text[:40] + '...' if len(text) > 40 else text}"


# ------------------------------------------------------------------------- running


def run_task(fn: Callable, args: tuple, kwargs: Mapping) -> dict:
    """Run ``fn(*args, **kwargs)`` on a worker; never raises.

    Returns ``{"ok", "value", "error", "seconds"}`` with the value passed through JSON (so it
    is exactly what the store will give back) and the error as ``"Type: message"``.
    """
    t0 = time.perf_counter()
    try:
        value = json.loads(json.dumps(fn(*args, **dict(kwargs)), allow_nan=True))
        return {"ok": True, "value": value, "error": None, "seconds": _since(t0)}
    except Exception as exc:  # a failed task is a result, the sweep goes on
        return {"ok": False, "value": None, "error": _describe(exc), "seconds": _since(t0)}


def _since(t0: float) -> float:
    return time.perf_counter() - t0


def _describe(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    if not text:
        text = traceback.format_exception_only(type(exc), exc)[-1].strip()
    return f"{type(exc).__name__}: {text}"


Progress = Callable[[int, int, TaskResult], None]


def run_sweep(
    fn: Callable,
    tasks: Iterable[SweepTask],
    *,
    store: ResultStore | str | os.PathLike | None = None,
    scheduler: object = "local",
    n_workers: int | None = None,
    retry_failed: bool = False,
    progress: Progress | None = None,
) -> list[TaskResult]:
    """Run ``fn`` on every task not already in ``store``; return the results in task order.

    Parameters
    ----------
    fn
        A module-level, pure function: ``fn(*task.args, **task.kwargs)`` returns a
        JSON-serialisable summary.
    tasks
        The grid. Tasks with the same content key run once.
    store
        A :class:`ResultStore` or the path of its JSON-lines file; ``None`` keeps nothing.
    scheduler
        ``"local"`` (default): an embedded ``distributed.LocalCluster`` of ``n_workers``
        single-threaded worker processes (default: the machine's cores), started and closed
        here; ``"serial"``: in this process, one task after another; an address
        ``"tcp://host:port"`` of a running Dask scheduler; or a ``distributed.Client``.
    n_workers
        Workers of the embedded cluster (``scheduler="local"`` only).
    retry_failed
        Run again the tasks whose stored result is a failure (default: keep them).
    progress
        Called as ``progress(done, total, result)`` after every result, cached ones included.

    Raises
    ------
    ParameterError
        Unknown ``scheduler`` or a bad ``n_workers``; or the scheduler cannot be reached.
    InputError
        ``fn`` is not importable, or an argument has no content key.
    """
    check_scheduler(scheduler)
    tasks = list(tasks)
    keys = [content_key(fn, t.args, t.kwargs) for t in tasks]
    store = ResultStore(store) if isinstance(store, str | os.PathLike) else store
    known = store.load() if store is not None else {}
    done: dict[str, TaskResult] = {k: r for k, r in known.items() if r.ok or not retry_failed}
    todo = _unique([(k, t) for k, t in zip(keys, tasks, strict=True) if k not in done])
    counter = _Counter(len(set(keys)), progress)
    for key in dict.fromkeys(keys):
        if key in done:
            counter.tick(done[key])
    if todo:
        for result in _execute(fn, todo, scheduler, n_workers):
            if store is not None:
                store.append(result)
            done[result.key] = result
            counter.tick(result)
    return [_relabel(done[k], t) for k, t in zip(keys, tasks, strict=True)]


@dataclass
class _Counter:
    total: int
    progress: Progress | None
    done: int = 0

    def tick(self, result: TaskResult) -> None:
        self.done += 1
        if self.progress is not None:
            self.progress(self.done, self.total, result)


def _unique(pairs: list[tuple[str, SweepTask]]) -> list[tuple[str, SweepTask]]:
    return list(dict(pairs).items())


def _relabel(result: TaskResult, task: SweepTask) -> TaskResult:
    """The result under the label of ``task`` (the same content may carry another label)."""
    return dataclasses.replace(result, label=_json_label(task.label))


def _json_label(label: Mapping) -> dict:
    try:
        return json.loads(json.dumps(dict(label)))
    except (TypeError, ValueError) as exc:
        raise InputError(f"a sweep task's label must be JSON-serialisable: {exc}") from exc


def _result(key: str, task: SweepTask, out: dict) -> TaskResult:
    return TaskResult(key=key, label=_json_label(task.label), **out)


def check_scheduler(scheduler: object) -> None:
    """Raise :class:`ParameterError` unless ``scheduler`` is one :func:`run_sweep` takes."""
    if isinstance(scheduler, str):
        if scheduler in ("local", "serial") or scheduler.startswith(SCHEMES):
            return
    else:
        from distributed import Client

        if isinstance(scheduler, Client):
            return
    raise ParameterError(
        "`scheduler` must be 'local', 'serial', an address like 'tcp://host:8786' or a "
        f"distributed.Client; got {scheduler!r}"
    )


def _execute(fn, todo, scheduler, n_workers):
    """Yield the :class:`TaskResult` of each ``(key, task)`` in ``todo`` as it finishes."""
    if isinstance(scheduler, str) and scheduler == "serial":
        for key, task in todo:
            yield _result(key, task, run_task(fn, task.args, task.kwargs))
        return
    with _ClientFor(scheduler, n_workers) as client:
        yield from _on_dask(client, fn, todo)


def _on_dask(client, fn, todo):
    from distributed import as_completed

    futures = {}
    for key, task in todo:
        fut = client.submit(
            run_task, fn, task.args, dict(task.kwargs), key=f"sweep-{key}", pure=False
        )
        futures[fut] = (key, task)
    for fut in as_completed(list(futures)):
        key, task = futures.pop(fut)
        try:
            out = fut.result()
        except Exception as exc:  # the worker died or the task could not be sent
            out = {"ok": False, "value": None, "error": _describe(exc), "seconds": math.nan}
        fut.release()
        yield _result(key, task, out)


class _ClientFor:
    """Context manager: a ``distributed.Client`` for ``scheduler``, closed on exit if ours."""

    def __init__(self, scheduler, n_workers):
        self.scheduler, self.n_workers = scheduler, n_workers
        self.owned: list = []

    def __enter__(self):
        from distributed import Client

        s = self.scheduler
        if isinstance(s, Client):
            return s
        if s == "local":
            cluster = local_cluster(self.n_workers)
            self.owned.append(cluster)
            client = Client(cluster)
        else:
            client = _connect(s)
        self.owned.insert(0, client)
        return client

    def __exit__(self, *exc):
        for item in self.owned:
            item.close()
        return False


def local_cluster(n_workers: int | None = None):
    """An embedded ``distributed.LocalCluster``: ``n_workers`` single-threaded processes.

    Default: one worker per usable CPU (:func:`~fdcontrol._cpus.usable_cpus`). The dashboard
    is off, and with it the workers' statistical profiler (:data:`WORKER_CONFIG`), which
    samples every thread's stack every 10 ms for the dashboard's profile page: on the fleet
    replay it cost about a tenth of each worker's CPU time (docs/fleet.md). Dask's nanny sets
    ``OMP/MKL/OPENBLAS_NUM_THREADS = 1`` in each worker, so the workers do not oversubscribe
    the cores.
    """
    import dask
    from distributed import LocalCluster

    n = usable_cpus() if n_workers is None else n_workers
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ParameterError(f"`n_workers` must be an integer >= 1, got {n_workers!r}")
    # the nannies take the configuration they start with to their worker processes
    with dask.config.set(WORKER_CONFIG):
        return LocalCluster(
            n_workers=int(n), threads_per_worker=1, processes=True, dashboard_address=None
        )


#: The Dask configuration of the embedded cluster's workers: no statistical profiler (it
#: feeds the dashboard, which is off). On an existing cluster the same is
#: ``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False`` in each worker's environment.
WORKER_CONFIG = {"distributed.worker.profile.enabled": False}


def _connect(address: str):
    from distributed import Client

    try:
        return Client(address, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        raise ParameterError(
            f"cannot reach the Dask scheduler at `scheduler` = {address!r} within "
            f"{CONNECT_TIMEOUT:g} s: {_describe(exc)}"
        ) from exc
