"""A tiny simulation declared as a spec, for CLI and framework tests."""

import dataclasses

import numpy as np

from ofc_mj.sims.base import Claim
from ofc_mj.sims.framework import Outcome, SimSpec


@dataclasses.dataclass(frozen=True)
class Config:
    n_trials: int = 50
    fail_in_plot: bool = False

    @classmethod
    def quick(cls):
        return cls(n_trials=5)


def science(config, ctx):
    rng = np.random.default_rng(ctx.seed)
    x = rng.standard_normal(config.n_trials)
    metrics = {e: {"mean": float(x.mean()), "n": config.n_trials} for e in ctx.engines}
    return Outcome(expected_cost=1.0, metrics=metrics, data={"x": x})


def claims(metrics, *, config, expected_cost):
    return [Claim("positive_n", "n > 0", config["n_trials"] > 0, {"n": config["n_trials"]})]


def plot(result):
    if result.config["fail_in_plot"]:
        raise RuntimeError("plot failed on purpose")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.hist(result.data["x"])
    return {"hist": fig}


SPEC = SimSpec(name="fake", title="Fake", description="a fake simulation for tests",
               config=Config, science=science, claims=claims, plot=plot)


@dataclasses.dataclass(frozen=True)
class FailingConfig(Config):
    """The fake simulation whose figures always fail."""

    fail_in_plot: bool = True


#: A second fake simulation, whose figures fail (a multi-simulation run's faults).
FAILING_SPEC = dataclasses.replace(SPEC, name="fake_fails", config=FailingConfig)
