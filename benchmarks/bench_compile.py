r"""Benchmark: the solver's cold compilation (an empty numba cache, one process).

Each repeat starts a fresh Python process with ``NUMBA_CACHE_DIR`` set to an
empty temporary folder, so that numba compiles every kernel of
:mod:`ofc_mj._kernels` and :mod:`ofc_mj._kernels_ops` from scratch.  In that
process it times:

  import    ``import ofc_mj.controller`` (numpy, numba, the package);
  compile   the first ``solve`` of the notes' via-point task (n = 10, T = 60):
            the cold compilation (its solve itself takes milliseconds);
  rest      a set of further solves that covers every kind of argument the
            kernels take -- time-invariant and time-varying stacks, sparse and
            dense operators, every noise term (C, C0, D, D0, E0, S1), an
            ``init``, a solve that stops at ``max_iter`` (ConvergenceWarning)
            and the forward and backward SolverError paths: zero when one
            specialisation per kernel serves them all;

then, with the solver compiled, :mod:`ofc_mj.refine`'s kernels
(:mod:`ofc_mj._refine_kernels`, :mod:`ofc_mj._refine_ops`):

  refine    the first ``refine`` of :mod:`ofc_mj.sims.internal_noise`'s quick
            task (n = 10, T = 60, internal noise 0.5): their cold compilation
            (the refine itself takes tens of milliseconds);
  refine_rest  further refines, gradients and joint moments that cover what
            the kernel takes (every noise term or none, read-only gains):
            zero when one specialisation serves them all;

and counts the specialisations each dispatcher holds.  A second process on
the same (now filled) cache times the loads from the cache (``cached``).
The machine may be shared, so both the wall time and the process's CPU time
are reported (the CPU time is what the compilation itself costs; the wall time
also counts waiting for the cores), and before each cold process a fixed
pure-Python loop (20 million integer additions) is timed: the machine's speed at
the time, to read the absolute times by.

``--compare-defaults`` also runs, after each cold process, one whose kernels
compile with numba's default LLVM options instead of the package's
(:mod:`ofc_mj._jit`), and reports the paired ratio of their compile times.

    python benchmarks/bench_compile.py [--repeat 1] [--compare-defaults] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, time, warnings
t0, c0 = time.perf_counter(), time.process_time()
import numpy as np
from ofc_mj import _jit, _kernels, _kernels_ops
if {defaults}:  # numba's own values: llvm_options() then changes nothing
    from numba.core import config
    _jit.LLVM_OPTIONS.update(OPT=int(config.OPT), LOOP_VECTORIZE=config.LOOP_VECTORIZE)
from ofc_mj.controller import ConvergenceWarning, SolverError, solve
from ofc_mj.problem import Problem
sys.path.insert(0, {bench!r})
from bench_solver import viapoint_problem, delayed
t1, c1 = time.perf_counter(), time.process_time()
base = viapoint_problem()
solve(base)
t2, c2 = time.perf_counter(), time.process_time()

rng = np.random.default_rng(0)
def psd(k, s):
    X = rng.standard_normal((k, k))
    return s * X @ X.T / k + 0.1 * np.eye(k)
n, m, p, T = 4, 2, 3, 9
noise = dict(C=0.3 * rng.standard_normal((2, m, m)), C0=0.2 * rng.standard_normal((n, 2)),
             D=0.2 * rng.standard_normal((2, p, n)), D0=0.3 * rng.standard_normal((p, p)),
             E0=0.1 * rng.standard_normal((n, 2)), S1=psd(n, 0.1), x1=np.ones(n))
Q = np.array([psd(n, 0.3) for _ in range(T)])
tv = Problem(np.eye(n) + 0.3 * rng.standard_normal((T - 1, n, n)),
             rng.standard_normal((T - 1, n, m)), rng.standard_normal((T - 1, p, n)),
             Q, np.array([psd(m, 0.5) for _ in range(T - 1)]), **noise)
ti = Problem(np.eye(n) + np.diag(0.1 * np.ones(n - 1), 1), rng.standard_normal((n, m)),
             np.eye(p, n), Q, psd(m, 0.5), **noise)
plain = Problem(tv.A[0], tv.B[0], tv.H[0], Q, np.eye(m), x1=np.ones(n))
for pr in (delayed(base, 4), tv, ti, plain):
    solve(pr)
solve(tv, init=solve(tv))
with warnings.catch_warnings():
    warnings.simplefilter("ignore", ConvergenceWarning)
    solve(tv, max_iter=1)
for A, S1 in ((1e200 * np.eye(n), np.eye(n)), (1e120 * np.eye(n), None)):
    try:
        solve(Problem(A, np.ones((n, m)), np.eye(p, n), Q, np.eye(m), D0=np.eye(p),
                      x1=np.ones(n), S1=S1))
    except SolverError:
        pass
t3, c3 = time.perf_counter(), time.process_time()
import dataclasses
from ofc_mj import _refine_kernels, _refine_ops
from ofc_mj.refine import gradient, joint_moments, refine
from ofc_mj.sims import internal_noise
cfg = internal_noise.Config.quick()
task = internal_noise.build_task(cfg, 0.5).problem
start = solve(task)
t4, c4 = time.perf_counter(), time.process_time()
refine(task, start, tol=cfg.tol)
t5, c5 = time.perf_counter(), time.process_time()
bare = dataclasses.replace(tv, C=None, C0=None, D=None, D0=None, E0=None, S1=None)
for pr in (tv, ti, bare):
    sol = solve(pr)
    L, K = sol.L.copy(), sol.K.copy()
    L.flags.writeable = K.flags.writeable = False
    gradient(pr, L, K)
    joint_moments(pr, L, K)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        refine(pr, sol, max_iter=4)
t6, c6 = time.perf_counter(), time.process_time()
specs = {{}}
for mod in (_kernels, _kernels_ops, _refine_kernels, _refine_ops):
    for name in dir(mod):
        d = getattr(mod, name)
        if (hasattr(d, "overloads") and getattr(d, "__module__", None) == mod.__name__
                and d.overloads):  # compiled (inlined functions have none)
            specs[mod.__name__.rsplit(".", 1)[1] + "." + name] = len(d.overloads)
print(json.dumps(dict(import_wall=t1 - t0, import_cpu=c1 - c0, compile_wall=t2 - t1,
                      compile_cpu=c2 - c1, rest_wall=t3 - t2, rest_cpu=c3 - c2,
                      refine_wall=t5 - t4, refine_cpu=c5 - c4, refine_rest_wall=t6 - t5,
                      refine_rest_cpu=c6 - c5, specialisations=specs)))
"""


def machine_reference() -> float:
    """Seconds of a fixed pure-Python loop (20 million integer additions)."""
    t0, total = time.perf_counter(), 0
    for i in range(20_000_000):
        total += i
    return time.perf_counter() - t0


def run_child(cache_dir: str, *, defaults: bool = False) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    code = CHILD.format(bench=str(ROOT / "benchmarks"), defaults=defaults)
    # run in the (empty) cache folder: the package is imported from where Python finds it
    # (the installed one, or PYTHONPATH's), not from the working directory
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=cache_dir, check=True, capture_output=True,
        text=True,
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="cold processes (median)")
    ap.add_argument("--compare-defaults", action="store_true",
                    help="also compile with numba's default LLVM options (paired ratio)")
    ap.add_argument("--json", type=pathlib.Path, default=None, help="write results here")
    args = ap.parse_args(argv)

    cold, cached, defaults, reference = [], [], [], []
    for _ in range(args.repeat):
        reference.append(machine_reference())
        with tempfile.TemporaryDirectory(prefix="ofc_mj_numba_") as cache_dir:
            cold.append(run_child(cache_dir))
            cached.append(run_child(cache_dir))
        if args.compare_defaults:
            with tempfile.TemporaryDirectory(prefix="ofc_mj_numba_") as cache_dir:
                defaults.append(run_child(cache_dir, defaults=True))

    def med(runs, key):
        return statistics.median(r[key] for r in runs)

    res = {
        k: med(cold, k)
        for k in (
            "import_wall",
            "import_cpu",
            "compile_wall",
            "compile_cpu",
            "rest_wall",
            "rest_cpu",
            "refine_wall",
            "refine_cpu",
            "refine_rest_wall",
            "refine_rest_cpu",
        )
    }
    res["cached_compile_wall"] = med(cached, "compile_wall")
    res["cached_compile_cpu"] = med(cached, "compile_cpu")
    res["cached_refine_wall"] = med(cached, "refine_wall")
    res["cached_refine_cpu"] = med(cached, "refine_cpu")
    res["specialisations"] = cold[-1]["specialisations"]
    res["repeat"] = args.repeat
    res["machine_reference_s"] = reference
    print(
        f"cold compile of the solver (empty NUMBA_CACHE_DIR, one process, median of "
        f"{args.repeat}): {res['compile_wall']:.1f} s wall, {res['compile_cpu']:.1f} s CPU"
        f" (runs: {', '.join(f'{w:.1f}' for w in (r['compile_wall'] for r in cold))} s)"
    )
    print(
        f"  machine reference (20 M pure-Python additions): "
        f"{', '.join(f'{r:.2f}' for r in reference)} s before the cold runs"
    )
    print(
        f"  import {res['import_wall']:.2f} s wall ({res['import_cpu']:.2f} s CPU); "
        f"the covering set of further solves {res['rest_wall']:.2f} s wall "
        f"({res['rest_cpu']:.2f} s CPU); from the filled cache "
        f"{res['cached_compile_wall']:.2f} s wall ({res['cached_compile_cpu']:.2f} s CPU)"
    )
    print(
        f"cold compile of refine's kernels (the solver compiled): {res['refine_wall']:.1f} s "
        f"wall, {res['refine_cpu']:.1f} s CPU; the covering set of further calls "
        f"{res['refine_rest_wall']:.2f} s wall ({res['refine_rest_cpu']:.2f} s CPU); from the "
        f"filled cache {res['cached_refine_wall']:.2f} s wall ({res['cached_refine_cpu']:.2f} s "
        f"CPU)"
    )
    if defaults:
        for key in ("compile_cpu", "refine_cpu"):
            res[f"defaults_{key}"] = med(defaults, key)
            res[f"ratio_{key}"] = statistics.median(
                a[key] / b[key] for a, b in zip(cold, defaults, strict=True))
        print(
            f"  with numba's default LLVM options instead: the solver "
            f"{res['defaults_compile_cpu']:.1f} s CPU, refine {res['defaults_refine_cpu']:.1f}"
            f" s CPU; the package's options take {res['ratio_compile_cpu']:.2f}x and "
            f"{res['ratio_refine_cpu']:.2f}x of that (medians of paired runs)"
        )
    specs = res["specialisations"]
    many = {k: v for k, v in specs.items() if v > 1}
    print(
        f"  {sum(specs.values())} specialisations in {len(specs)} compiled functions"
        + (f"; more than one: {many}" if many else "; one each")
    )
    if args.json is not None:
        args.json.write_text(json.dumps(res, indent=2))
    return res


if __name__ == "__main__":
    main()
