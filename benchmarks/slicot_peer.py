"""SLICOT's H∞ synthesis (SB10AD through python-control's ``hinfsyn``) as a benchmark peer,
run in a spawned child with a time limit and timed inside it."""

from __future__ import annotations

import multiprocessing as mp
import time

import numpy as np

from fdcontrol.runtime.controller import io_controller


def _child(g, queue) -> None:
    import control

    ny, ncon = g.C2.shape[0], g.B2.shape[1]
    d = np.block([[g.D11, g.D12], [g.D21, np.zeros((ny, ncon))]])
    sys = control.ss(g.A, np.hstack([g.B1, g.B2]), np.vstack([g.C1, g.C2]), d)
    t0 = time.perf_counter()
    k, _, gam, _ = control.hinfsyn(sys, ny, ncon)
    queue.put((time.perf_counter() - t0, float(gam), k.A, k.B, k.C, k.D))


def hinfsyn_in_child(g, nu: int, timeout: float):
    """``(seconds, γ, controller)`` of ``hinfsyn`` on the standard plant ``g`` (fields A, B1,
    B2, C1, C2, D11, D12, D21; the controller's first ``nu`` outputs are ``u``, the rest ``r``),
    or a reason string when it times out (``timeout`` s) or dies."""
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_child, args=(g, queue))
    proc.start()
    proc.join(timeout)
    if proc.is_alive():
        proc.terminate()
        proc.join()
        return f"timeout after {timeout:g} s"
    if queue.empty():
        return f"failed (exit code {proc.exitcode})"
    secs, gam, a, b, c, d = queue.get()
    return secs, gam, io_controller(a=a, b_y=b, c=c[:nu], d=d[:nu], c_r=c[nu:], d_ry=d[nu:])
