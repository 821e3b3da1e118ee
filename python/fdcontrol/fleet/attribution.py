"""Which fault input (and sensor) a partition's findings point at, from its alarms alone.

A finding (:class:`~fdcontrol.fleet.findings.Finding`) is a burst of one residual channel.
One fault can raise findings on several channels: on the estimate of its own fault input
and on that estimate's whitened innovation, and, when the whitening filter is one filter of
all the estimates (the deployable detection's 2 × 2 filter of ``r_f3``, ``r_f4``), on the
whitened innovation of *another* input too: a drift on ``Zr`` makes ``w_f3`` alarm seconds
after ``w_f4`` and ``r_f4``. So the findings are attributed per *event*, not per channel:

- **channels**: a residual named ``w_X`` is the whitened innovation of the estimate of the
  fault input ``X`` (it mixes the inputs); ``r_X`` and any other name (``X`` itself) is an
  estimate of ``X`` (it isolates ``X`` when the design decouples the faults);
- **event**: the findings of one partition whose bursts overlap in time (a finding joins when
  its first alarm is at most ``gap`` seconds after the last alarm of those before it);
- **faults of an event**: its inputs in the order of their first alarm; an input whose
  *estimate* channel has a finding in the event is a fault, confirmed by that estimate (the
  estimates isolate the sensor); an input with whitened findings only is a fault when no
  fault of the event started before it (a fault's signature reaches its own channels first
  and the other inputs' whitened innovations later, through the filter's mixing: the first
  alarm names the input, as for a controller with whitened channels only or a fault below
  the estimates' thresholds);
- every other finding (a whitened channel of an input that is not a fault, starting after a
  fault of its event) is the event's first fault's, listed as ``also``: neither a fault of
  its own nor false alarms.

A fault's onset and first alarm are those of its own channels' findings (Page's onset of the
earliest). The sensor is the controller file's ``provenance.fault_sensors`` entry of the input
(``fdcontrol fleet simulate`` writes it from the plant's ``Df``: the output each sensor fault
enters), else unknown. :func:`compare_truth` matches these faults to a ``truth.json``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from fdcontrol.fleet.findings import GAP, Finding

__all__ = ["Fault", "attribute", "channel_input", "compare_truth", "events"]


def channel_input(name: str) -> tuple[str, bool]:
    """``(fault input, whitened)`` of the residual channel ``name``: ``w_X`` is ``(X, True)``,
    ``r_X`` is ``(X, False)``, any other name ``(name, False)``."""
    if name.startswith("w_") and len(name) > 2:
        return name[2:], True
    if name.startswith("r_") and len(name) > 2:
        return name[2:], False
    return name, False


@dataclass(frozen=True)
class Fault:
    """A fault the findings of one partition point at; times in seconds since 00:00 UTC of
    ``date``. ``channels`` are its own channels with a finding (``first_alarms``, s, theirs),
    ``also`` the other inputs' whitened channels its event raised; ``rule`` says how the
    input was chosen (``"estimate"``: confirmed by its estimate's finding, ``"earliest"``:
    no estimate alarmed, the earliest first alarm)."""

    vehicle: str
    date: str
    fault: str
    sensor: str | None
    onset: float
    first_alarm: float
    last_alarm: float
    channels: tuple[str, ...]
    first_alarms: tuple[float, ...]
    also: tuple[str, ...]
    rule: str
    alarms: int


def events(findings: list[Finding], gap: float = GAP) -> list[list[Finding]]:
    """The findings grouped into events (module docstring), each sorted by first alarm; the
    events in order of vehicle, date and first alarm."""
    by_partition: dict[tuple[str, str], list[Finding]] = {}
    for f in findings:
        by_partition.setdefault((f.vehicle, f.date), []).append(f)
    out: list[list[Finding]] = []
    for key in sorted(by_partition):
        group: list[Finding] = []
        end = 0.0
        for f in sorted(by_partition[key], key=lambda f: (f.first_alarm, f.channel)):
            if group and f.first_alarm > end + gap:
                out.append(group)
                group = []
            end = max(end, f.last_alarm) if group else f.last_alarm
            group.append(f)
        if group:
            out.append(group)
    return out


def _fault(own: list[Finding], also: list[Finding], rule: str, sensors) -> Fault:
    first = min(own, key=lambda f: f.first_alarm)
    name = channel_input(first.channel)[0]
    return Fault(
        vehicle=first.vehicle,
        date=first.date,
        fault=name,
        sensor=(sensors or {}).get(name),
        onset=first.onset,
        first_alarm=first.first_alarm,
        last_alarm=max(f.last_alarm for f in own + also),
        channels=tuple(f.channel for f in own),
        first_alarms=tuple(f.first_alarm for f in own),
        also=tuple(f.channel for f in also),
        rule=rule,
        alarms=sum(f.alarms for f in own + also),
    )


def attribute(
    findings: list[Finding], sensors: dict[str, str] | None = None, gap: float = GAP
) -> list[Fault]:
    """The faults ``findings`` point at (module docstring); ``sensors`` maps a fault input to
    its sensor's name. In an event, the inputs are taken in the order of their first alarm:
    one with an estimate's finding is a fault (``"estimate"``), one whose findings are all
    whitened is a fault (``"earliest"``) when no fault of the event started before it, else
    its findings are the event's first fault's (``also``)."""
    faults: list[Fault] = []
    for event in events(findings, gap):
        by_input: dict[str, list[Finding]] = {}
        for f in event:  # in order of first alarm, so the inputs are too
            by_input.setdefault(channel_input(f.channel)[0], []).append(f)
        chosen: list[tuple[list[Finding], str]] = []
        also: list[Finding] = []
        for own in by_input.values():
            if any(not channel_input(f.channel)[1] for f in own):
                chosen.append((own, "estimate"))
            elif not chosen:
                chosen.append((own, "earliest"))
            else:
                also += own
        faults += [
            _fault(own, also if i == 0 else [], rule, sensors)
            for i, (own, rule) in enumerate(chosen)
        ]
    return faults


def compare_truth(faults: list[Fault], truth: list[dict]) -> dict:
    """Each injected fault of ``truth`` (``vehicle``, ``date``, ``residual``, ``onset`` s,
    ``max_delay`` s, optionally ``fault`` (the input; else ``residual``'s), ``sensor`` and
    ``channels``: every residual that estimates the fault, each with its own ``max_delay``)
    found or missed. Found by an attributed fault of its vehicle, date and input (and sensor,
    when both name one) one of whose own channels (``residual`` with ``max_delay``, those of
    ``channels`` with theirs) has its first alarm in ``[onset, onset + max_delay]``;
    ``found_on`` lists those channels, ``also_on`` the event's other channels, ``delay`` is
    the earliest of those first alarms', ``estimated_onset`` the fault's onset. The faults
    that match no injected one are *unexpected*; ``exact`` when every injected fault is found
    and nothing else is."""
    used: set[int] = set()
    rows = []
    for fault in truth:
        name = fault.get("fault") or channel_input(fault["residual"])[0]
        windows = {fault["residual"]: fault["max_delay"]}
        for channel, spec in (fault.get("channels") or {}).items():
            windows.setdefault(channel, spec["max_delay"])
        match, found_on, delay = None, [], None
        for i, f in enumerate(faults):
            if i in used or (f.vehicle, f.date, f.fault) != (fault["vehicle"], fault["date"], name):
                continue
            if f.sensor is not None and fault.get("sensor") not in (None, f.sensor):
                continue
            on = [
                (c, t - fault["onset"])
                for c, t in zip(f.channels, f.first_alarms, strict=True)
                if c in windows and 0.0 <= t - fault["onset"] <= windows[c]
            ]
            if on:
                match, found_on, delay = i, [c for c, _ in on], min(d for _, d in on)
                used.add(i)
                break
        found = None if match is None else faults[match]
        rows.append(
            {
                **fault,
                "found": found is not None,
                "found_on": found_on,
                "also_on": [] if found is None else list(found.also),
                "found_sensor": None if found is None else found.sensor,
                "delay": delay,
                "estimated_onset": None if found is None else found.onset,
            }
        )
    unexpected = [asdict(f) for i, f in enumerate(faults) if i not in used]
    exact = all(r["found"] for r in rows) and not unexpected
    return {"faults": rows, "unexpected": unexpected, "exact": exact}
