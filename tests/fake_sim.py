"""A tiny simulation module following the template, for CLI tests."""

import dataclasses

import numpy as np

from ofc_mj.sims.base import Claim, SimResult, check_engine, config_dict

NAME = "fake"
DESCRIPTION = "a fake simulation for tests"


@dataclasses.dataclass(frozen=True)
class Config:
    n_trials: int = 50
    fail_in_plot: bool = False

    @classmethod
    def quick(cls):
        return cls(n_trials=5)


def run(config, *, seed, engine="both"):
    engines = check_engine(engine)
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(config.n_trials)
    metrics = {e: {"mean": float(x.mean()), "n": config.n_trials} for e in engines}
    return SimResult(
        sim=NAME, seed=seed, quick=False, config=config_dict(config), expected_cost=1.0,
        metrics=metrics, claims=[Claim("positive_n", "n > 0", config.n_trials > 0, {"n": 1})],
        data={"x": x}, runtime_s=0.0,
    )


def plot(result):
    if result.config["fail_in_plot"]:
        raise RuntimeError("plot failed on purpose")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.hist(result.data["x"])
    return {"hist": fig}
