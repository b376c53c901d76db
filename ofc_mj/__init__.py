"""ofc_mj: optimal feedback control with multiplicative-noise LQG, checked in MuJoCo.

Public names are re-exported here and loaded on first use, so that importing
``ofc_mj`` stays cheap (no MuJoCo, no matplotlib) until a name is needed.

    Problem        the modified LQG problem (ofc_mj.problem)
    Solution       solver output (ofc_mj.controller)
    solve          iterative Kalman-LQG solver (ofc_mj.controller)
    Trajectories   Monte Carlo output of either engine (ofc_mj.simulate)
    Noise          explicit noise draws, for common random numbers (ofc_mj.simulate)
    draw_noise     draw a Noise for a problem (ofc_mj.simulate)
    simulate       linear-model Monte Carlo (ofc_mj.simulate)
    augment_delay  extra sensory delay by state augmentation (ofc_mj.delay)
    Delayed        augmented problem plus maps back (ofc_mj.delay)
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "Problem": "ofc_mj.problem",
    "Solution": "ofc_mj.controller",
    "solve": "ofc_mj.controller",
    "ConvergenceWarning": "ofc_mj.controller",
    "SolverError": "ofc_mj.controller",
    "Trajectories": "ofc_mj.simulate",
    "Noise": "ofc_mj.simulate",
    "draw_noise": "ofc_mj.simulate",
    "simulate": "ofc_mj.simulate",
    "augment_delay": "ofc_mj.delay",
    "Delayed": "ofc_mj.delay",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'ofc_mj' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
