"""The simulations of the supplementary notes, one module each.

``REGISTRY`` maps a simulation's name to its module; modules are imported on
first use (:func:`get`).  See :mod:`ofc_mj.sims.base` for the module template.
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType

REGISTRY: dict[str, str] = {
    "sim1": "ofc_mj.sims.sim1_redundant_reach",
    "sim2": "ofc_mj.sims.sim2_two_masses",
    "sim3": "ofc_mj.sims.sim3_via_points",
    "sim4": "ofc_mj.sims.sim4_small_target",
    "sim5": "ofc_mj.sims.sim5_throwing",
    "sim6": "ofc_mj.sims.sim6_tracking_throw",
    "sim7": "ofc_mj.sims.sim7_arm_synergy",
    "sim8": "ofc_mj.sims.sim8_arm_tracking",
    "sim9": "ofc_mj.sims.sim9_arm_sinusoid",
    "sim10": "ofc_mj.sims.sim10_arm_posture",
}


def names() -> list[str]:
    """Names of the simulations that are installed, in order."""
    out = []
    for name, module in REGISTRY.items():
        if importlib.util.find_spec(module) is not None:
            out.append(name)
    return out


def get(name: str) -> ModuleType:
    """The module of simulation ``name``."""
    if name not in REGISTRY:
        raise ValueError(f"unknown simulation {name!r}; choose from {', '.join(names())}")
    return importlib.import_module(REGISTRY[name])
