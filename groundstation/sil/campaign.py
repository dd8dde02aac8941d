"""Monte-Carlo campaigns: one scenario over many seeds and vehicle parameter spreads.

Each run is an independent process-pool task flying without a link (the metrics come
from truth; MAVLink adds nothing to them), so a campaign scales with ``jobs``. The
spreads perturb the *simulated* vehicle only (the flight software keeps its nominal
description, as a real vehicle's would): mass, inertia, lever arm, thrust and the
reaction-torque fraction, drawn from a generator seeded by the run's seed.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from groundstation.sim.scenarios import Scenario
from groundstation.vehicle import DEFAULT_VEHICLE, VehicleDescription


@dataclass(frozen=True)
class Spreads:
    """Relative (1 sigma) or absolute spreads of the simulated vehicle."""

    mass_rel: float = 0.03
    inertia_rel: float = 0.10
    lever_m: float = 0.01
    thrust_rel: float = 0.03
    reaction_fraction_abs: float = 0.05

    def apply(self, v: VehicleDescription, seed: int) -> VehicleDescription:
        rng = np.random.default_rng([seed, 0x5EED])
        n = rng.standard_normal(5)
        ixx, iyy, izz = v.inertia_kg_m2
        k = 1.0 + self.inertia_rel * n[1]
        return replace(
            v, mass_kg=v.mass_kg * (1.0 + self.mass_rel * n[0]),
            inertia_kg_m2=(ixx * k, iyy * k, izz * k),
            gimbal_below_cg_m=v.gimbal_below_cg_m + self.lever_m * n[2],
            main_thrust_max_n=v.main_thrust_max_n * (1.0 + self.thrust_rel * n[3]),
            main_reaction_torque_fraction=min(1.0, max(
                0.0, v.main_reaction_torque_fraction + self.reaction_fraction_abs * n[4])))


NO_SPREADS = Spreads(0.0, 0.0, 0.0, 0.0, 0.0)


def _one(args: tuple[Scenario, int, Spreads, dict[str, float] | None]) -> dict[str, Any]:
    from groundstation.gnc_mirror.params import ParamTable
    from groundstation.sil.runner import RunOptions, run

    scenario, seed, spreads, overrides = args
    plant = spreads.apply(DEFAULT_VEHICLE, seed)
    params = ParamTable(overrides) if overrides else None
    res = run(scenario, RunOptions(seed=seed, link=False, params=params), plant=plant)
    return res.metrics


def run_campaign(scenario: Scenario, runs: int, *, jobs: int = 1, first_seed: int = 0,
                 spreads: Spreads = Spreads(), params: dict[str, float] | None = None,
                 progress=None) -> list[dict[str, Any]]:
    """Metrics of ``runs`` flights with seeds ``first_seed ..``; in ``jobs`` processes."""
    tasks = [(scenario, first_seed + i, spreads, params) for i in range(runs)]
    if jobs <= 1:
        out = []
        for t in tasks:
            out.append(_one(t))
            if progress:
                progress(len(out), runs)
        return out
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        out = []
        for m in pool.map(_one, tasks):
            out.append(m)
            if progress:
                progress(len(out), runs)
        return out


def failed(m: dict[str, Any], scenario: Scenario) -> bool:
    """A run fails when it crashed, or (landing scenarios) touched down too hard or tilted.

    Thresholds are the issue's targets: touchdown speed < 0.5 m/s and tilt < 5 deg.
    """
    if m.get("crashed"):
        return True
    if scenario.metrics.kind == "takeoff_land":
        speed, tilt = m.get("touchdown_speed_m_s"), m.get("touchdown_tilt_deg")
        return speed is None or speed >= 0.5 or tilt is None or tilt >= 5.0
    return False


def summarize(results: list[dict[str, Any]], scenario: Scenario) -> dict[str, Any]:
    """Distribution (mean, p5, p50, p95, max) of every numeric metric and the failure rate."""
    keys = [k for k, v in results[0].items() if isinstance(v, (int, float))
            and not isinstance(v, bool) and k not in ("seed",)] if results else []
    dist = {}
    for k in keys:
        vals = np.array([r[k] for r in results if r.get(k) is not None
                         and math.isfinite(r[k])], dtype=float)
        if vals.size == 0:
            continue
        dist[k] = {"mean": float(vals.mean()), "p5": float(np.percentile(vals, 5)),
                   "p50": float(np.percentile(vals, 50)),
                   "p95": float(np.percentile(vals, 95)), "max": float(vals.max()),
                   "n": int(vals.size)}
    fails = [r["seed"] for r in results if failed(r, scenario)]
    return {"scenario": scenario.name, "runs": len(results), "failures": len(fails),
            "failure_rate": len(fails) / len(results) if results else None,
            "failed_seeds": fails, "metrics": dist}
