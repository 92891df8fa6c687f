"""Results CSVs for the report tests: a real paper run and a synthetic multi-family table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ikbench.bench.cli import main

# A few paper variants: the proposed method, one converging and one failing multiplier.
PAPER_METHODS = ("spring_zeta", "multiplier:alpha=0.4", "multiplier:alpha=1.2")
SYNTHETIC_FAMILIES = ("reachable", "conflict", "unreachable")
SYNTHETIC_ROBOTS = ("paper9", "panda")
SYNTHETIC_METHODS = ("alpha_method", "beta_method", "gamma_method")


def run_paper(out: Path, *extra: str) -> Path:
    """``ikbench run --suite paper`` with :data:`PAPER_METHODS`; returns results.csv."""
    methods = [arg for spec in PAPER_METHODS for arg in ("--method", spec)]
    assert main(["run", "--suite", "paper", *methods, "--out", str(out), "--quiet", *extra]) == 0
    return out / "results.csv"


def _row(family: str, robot: str, index: int, method: str, rng: np.random.Generator) -> dict:
    verified = bool(rng.random() < 0.7)
    iterations = int(rng.integers(3, 80)) if verified else 200
    wall = iterations * float(rng.uniform(1e-5, 1e-4))
    ref = float(rng.uniform(10.0, 100.0)) if family == "conflict" else np.nan
    energy_l1 = ref + float(rng.exponential(1.0)) if family == "conflict" else rng.random()
    return {
        "problem_id": f"{family}/{robot}/{index:03d}",
        "suite": family,
        "family": family,
        "robot": robot,
        "dof": 7,
        "length_unit": "m" if robot == "panda" else "mm",
        "n_levels": 2,
        "n_targets": 2,
        "seed": 7,
        "stop_energy_tol": 0.1,
        "stop_position_tol_mm": np.nan,
        "stop_orientation_tol_deg": np.nan,
        "stop_levels": "0",
        "max_iter": 200,
        "method": method,
        "method_label": method,
        "non_default_params": "",
        "status": "converged" if verified else "max_iter",
        "verified": verified,
        "iterations": iterations,
        "wall_time_s": wall,
        "time_per_iter_s": wall / iterations,
        "energy_l0": float(rng.uniform(0.0, 0.1)) if verified else float(rng.uniform(1, 50)),
        "pos_err_mm_l0": float(rng.lognormal(-3.0, 2.0)),
        "rot_err_deg_l0": float(rng.lognormal(-4.0, 2.0)),
        "energy_ref_l0": np.nan,
        "energy_gap_l0": np.nan,
        "energy_l1": energy_l1,
        "pos_err_mm_l1": float(rng.lognormal(1.0, 1.0)),
        "rot_err_deg_l1": np.nan,
        "energy_ref_l1": ref,
        "energy_gap_l1": energy_l1 - ref,
        "t0_frame": "ee",
        "t0_target_mm": "1 2 3",
        "t0_level": 0,
        "t1_frame": "elbow",
        "t1_target_mm": "4 5 6",
        "t1_level": 1,
        "q0_rad": " ".join(["0"] * 7),
        "q_final_rad": " ".join(f"{v:.6g}" for v in rng.normal(size=7)),
        "versions": "ikbench=0.1.0;numpy=2",
    }


def synthetic_results(problems_per_robot: int = 6, seed: int = 0) -> pd.DataFrame:
    """Rows of every :data:`SYNTHETIC_FAMILIES` family x robot x method, random values."""
    rng = np.random.default_rng(seed)
    rows = [
        _row(family, robot, index, method, rng)
        for family in SYNTHETIC_FAMILIES
        for robot in SYNTHETIC_ROBOTS
        for index in range(problems_per_robot)
        for method in SYNTHETIC_METHODS
    ]
    return pd.DataFrame(rows)
