"""Issue 27 item 6: the COMPleib gaps (IH, NN11, TF1-TF3), today's code beside a baseline
revision in the same run, each certificate recomputed independently.

Run: ``python benchmarks/bench_compleib_gaps.py [--baseline-rev f5682e5] [--problems IH ...]
[--no-peer]``.

The baseline is the ``python/`` tree of ``--baseline-rev`` (``git archive``) with the
installed package's compiled ``fdcontrol._core`` copied in (valid while the Rust code is
unchanged between the two revisions; the script says which it used). Each (problem, tree)
runs ``synthesize(plant, require_certified=False)`` in its own child process. Columns: the
design's γ bound and its certified ``‖T_inf‖∞``, the closed loop's norm recomputed here by
SLICOT ``AB13DD`` from the plant's and the controller's matrices (no fdcontrol code: the
honesty check, ``AB13DD ≥ γ bound`` would be a false claim), seconds and method; and the
peer: SLICOT ``SB10AD`` (python-control ``hinfsyn``) on the full ε-regularisation
(``ε = 1e-4``, in the problem's own units) with its loop's ``AB13DD`` norm on the original
plant (an achieved norm, so an upper bound of the infimum), and the dkpy numbers the issue
quotes (verified by AB13DD there; not recomputed here). Nothing is asserted.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import compleib  # noqa: E402
from bench_compleib import Outcome, bounded  # noqa: E402

#: The issue's dkpy numbers (AB13DD-verified there): bisection, single LMI.
DKPY = {
    "IH": "— / 0.00019",
    "NN11": "0.0259 / 0.0459",
    "TF1": "0.2469",
    "TF2": "5200",
    "TF3": "0.2469",
}
DEFAULT_PROBLEMS = ("IH", "NN11", "TF1", "TF2", "TF3")
#: main when this work branched off.
BASELINE_REV = "f5682e5"

CHILD = r"""
import json, sys, time
sys.path.insert(0, {bench!r})
import compleib
from fdcontrol import synthesize
from fdcontrol.errors import FdcontrolError
name = {name!r}
t0 = time.perf_counter()
try:
    d = synthesize(compleib.load_plant(name), require_certified=False)
except FdcontrolError as exc:
    first = str(exc).splitlines()[0][:90]
    print(json.dumps({{"error": first, "seconds": time.perf_counter() - t0}}))
    raise SystemExit(0)
m = d.controller.matrices()
print(json.dumps({{
    "gamma": d.gamma, "verified": d.gamma_verified, "certified": bool(d.certified),
    "method": d.diagnostics.method, "seconds": time.perf_counter() - t0,
    "k": {{key: value.tolist() for key, value in m.items()}},
}}))
"""


def loop_norm(name: str, k: dict) -> float:
    """``AB13DD`` of the plant in feedback with the controller (4) ``k`` (its matrices by
    name); ``inf`` when unstable. Formed here from the matrices alone."""
    import slycot

    m = compleib.matrices(name)
    a, b1, b2, c1, c2 = m["A"], m["B1"], m["B"], m["C1"], m["C"]
    d11, d12, d21 = m["D11"], m["D12"], m["D21"]
    nk = len(k["a"])
    ak = np.array(k["a"], dtype=float).reshape(nk, nk)
    nu, ny = b2.shape[1], c2.shape[0]
    bu = np.array(k["b_u"]).reshape(nk, nu)
    by = np.array(k["b_y"]).reshape(nk, ny)
    ck = np.array(k["c"]).reshape(nu, nk)
    dk = np.array(k["d"]).reshape(nu, ny)
    # u = ck xk + dk y, xk' = ak xk + bu u + by y  ->  xk' = (ak + bu ck) xk + (by + bu dk) y
    ak, bk = ak + bu @ ck, by + bu @ dk
    acl = np.block([[a + b2 @ dk @ c2, b2 @ ck], [bk @ c2, ak]])
    bcl = np.vstack([b1 + b2 @ dk @ d21, bk @ d21])
    ccl = np.hstack([c1 + d12 @ dk @ c2, d12 @ ck])
    dcl = d11 + d12 @ dk @ d21
    if np.max(np.linalg.eigvals(acl).real) >= 0:
        return float("inf")
    n = acl.shape[0]
    e = np.eye(n)
    return float(
        slycot.ab13dd("C", "I", "N", "D", n, bcl.shape[1], ccl.shape[0], acl, e, bcl, ccl, dcl)[0]
    )


def slicot_peer(name: str, eps: float = 1e-4) -> tuple[float, float]:
    """SB10AD's γ on the full ε-regularisation of the problem and its loop's AB13DD norm on
    the original plant."""
    import control
    import slycot

    m = compleib.matrices(name)
    a, b1, b2, c1, c2 = m["A"], m["B1"], m["B"], m["C1"], m["C"]
    d11, d12, d21 = m["D11"], m["D12"], m["D21"]
    n, nu, ny = a.shape[0], b2.shape[1], c2.shape[0]
    b1r = np.hstack([b1, eps * np.eye(n), np.zeros((n, ny))])
    d21r = np.hstack([d21, np.zeros((ny, n)), eps * np.eye(ny)])
    c1r = np.vstack([c1, eps * np.eye(n), np.zeros((nu, n))])
    d12r = np.vstack([d12, np.zeros((n, nu)), eps * np.eye(nu)])
    d11r = np.zeros((c1r.shape[0], b1r.shape[1]))
    d11r[: d11.shape[0], : d11.shape[1]] = d11
    plant = control.ss(
        a,
        np.hstack([b1r, b2]),
        np.vstack([c1r, c2]),
        np.block([[d11r, d12r], [d21r, np.zeros((ny, nu))]]),
    )
    k, _, gam, _ = control.hinfsyn(plant, ny, nu)
    acl = np.block([[a + b2 @ k.D @ c2, b2 @ k.C], [k.B @ c2, k.A]])
    bcl = np.vstack([b1 + b2 @ k.D @ d21, k.B @ d21])
    ccl = np.hstack([c1 + d12 @ k.D @ c2, d12 @ k.C])
    dcl = d11 + d12 @ k.D @ d21
    if np.max(np.linalg.eigvals(acl).real) >= 0:
        return float(gam), float("inf")
    nc = acl.shape[0]
    out = slycot.ab13dd(
        "C", "I", "N", "D", nc, bcl.shape[1], ccl.shape[0], acl, np.eye(nc), bcl, ccl, dcl
    )
    return float(gam), float(out[0])


def peer_or_error(name: str) -> str:
    """:func:`slicot_peer` as a table cell (SLICOT's failure is a result)."""
    try:
        gam, norm = slicot_peer(name)
    except Exception as exc:  # a peer's failure is a result, whatever its type
        return f"fails ({type(exc).__name__})"
    return f"{gam:.5g} / {norm:.5g}"


def baseline_tree(rev: str) -> Path:
    """The ``python/`` folder of ``rev`` with the installed compiled core copied in."""
    import fdcontrol._core as core

    folder = Path(tempfile.mkdtemp(prefix="fdcontrol-gaps-"))
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "python"], check=True, capture_output=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    shutil.copy(core.__file__, folder / "python" / "fdcontrol" / Path(core.__file__).name)
    rust = subprocess.run(
        ["git", "-C", str(ROOT), "diff", "--quiet", rev, "--", "crates"], check=False
    ).returncode
    print(f"baseline: python/ at {rev}; Rust crates {'differ' if rust else 'unchanged'}")
    return folder / "python"


def run_child(name: str, python_path: str | None, timeout: float) -> dict:
    code = CHILD.format(bench=str(HERE), name=name)
    env = None
    if python_path is not None:
        import os

        env = {**os.environ, "PYTHONPATH": python_path}
    try:
        out = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            timeout=timeout,
            env=env,
            check=False,
        )
    except subprocess.TimeoutExpired:
        return {"error": f"stopped after {timeout:g} s", "seconds": timeout}
    lines = [line for line in out.stdout.splitlines() if line.startswith("{")]
    if not lines:
        return {"error": f"crashed: {out.stderr.strip().splitlines()[-1:]}", "seconds": 0.0}
    return json.loads(lines[-1])


def fmt(x: float | None) -> str:
    return "—" if x is None else f"{x:.5g}"


def cells(name: str, r: dict) -> list[str]:
    if "error" in r:
        return ["fails", "—", "—", f"{r['seconds']:.1f}", r["error"][:60]]
    norm = loop_norm(name, r["k"])
    honest = "" if norm <= r["gamma"] * (1 + 1e-3) else " (AB13DD above the bound!)"
    verified = fmt(r["verified"]) if r["certified"] else f"{fmt(r['verified'])} (not certified)"
    return [fmt(r["gamma"]), verified, fmt(norm) + honest, f"{r['seconds']:.1f}", r["method"]]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--baseline-rev", default=BASELINE_REV)
    parser.add_argument("--problems", nargs="*", default=list(DEFAULT_PROBLEMS))
    parser.add_argument("--no-peer", action="store_true", help="skip SLICOT SB10AD")
    parser.add_argument("--timeout", type=float, default=900.0, help="s per design")
    args = parser.parse_args()
    base = baseline_tree(args.baseline_rev)
    head = ["problem", "tree", "γ bound", "certified ‖T‖∞", "AB13DD ‖T‖∞", "s", "method"]
    print("| " + " | ".join([*head, "SB10AD ε=1e-4: γ / AB13DD", "dkpy (issue)"]) + " |")
    print("|" + "---|" * (len(head) + 2))
    for name in args.problems:
        peer = "not run"
        if not args.no_peer:
            got = bounded(peer_or_error, name, 60.0)
            peer = got.note if isinstance(got, Outcome) else got
        for tree, path in ((args.baseline_rev, str(base)), ("this branch", None)):
            r = run_child(name, path, args.timeout)
            row = [name, tree, *cells(name, r), peer, DKPY.get(name, "—")]
            print("| " + " | ".join(row) + " |", flush=True)
    shutil.rmtree(base.parent, ignore_errors=True)


if __name__ == "__main__":
    main()
