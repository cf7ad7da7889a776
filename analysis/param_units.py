"""Units of the config keys a sweep varies, for axis labels (the sensitivity figure's x axes).

A key's unit comes from its name's suffix where navexp's naming convention gives one (``_s`` seconds, ``_m``
metres, ``_mps`` m/s, ...), else from :data:`PARAM_UNITS`, the table of the other numeric keys (their units as
the parameter dataclasses' comments give them). ``"–"`` marks a dimensionless number, ``"count"`` an integer
count. ``tests/analysis/test_param_units.py`` walks every numeric field of :class:`navexp.config.schema.Config`
and fails when one has no unit here, so a new parameter cannot reach a figure with a bare name.
"""
from __future__ import annotations

from typing import Optional

__all__ = ["PARAM_UNITS", "param_unit", "param_label"]

#: name suffix -> unit (longest suffix first)
_SUFFIXES = (("_radps2", "rad/s²"), ("_mps2", "m/s²"), ("_radps", "rad/s"), ("_mps", "m/s"), ("_rad", "rad"),
             ("_gib", "GiB"), ("_m", "m"), ("_s", "s"))

#: last part (or whole dotted key) -> unit, for the numeric keys whose names carry no unit suffix
PARAM_UNITS = {
    # seeds and indices
    "seed": "–", "train_seed": "–", "known_seed": "–", "ompl_seed": "–",
    # env
    "env.T0": "s", "planner.T0": "s", "substeps": "count", "refine": "count", "refine_band": "× v_eps",
    "goal_tolerance": "m", "scale": "m/m", "known_fraction": "fraction of obstacles",
    "env.robot.m": "kg", "m_new": "kg", "env.robot.I": "kg·m²", "env.robot.R": "m", "env.robot.d": "m",
    "env.robot.r": "m", "env.robot.radius": "m", "v_max": "m/s", "omega_max": "rad/s",
    "viscous": "N·s/m", "mu": "–", "env.friction.v_eps": "m/s", "g": "m/s²",
    "force_max": "N", "torque_max": "N·m", "block_size": "count",
    # planner (eqs. 7, 12 and the MLP's training)
    "grid_cells": "count", "hidden": "count", "lr": "–", "lr_inc": "–", "lr_dec": "–", "max_perf_inc": "–",
    "momentum": "–", "mse_goal": "–", "max_epochs": "count", "snapshot_epoch": "count", "n_via": "count",
    "k_L": "–", "k_C": "–", "flow_dt": "s", "max_iterations": "count", "escape_gaps": "count",
    "escape_segments": "count", "ompl_iterations": "count", "ompl_batch": "count",
    # avoider (Fig. 6, eqs. 13-14, and the baselines)
    "K": "m/s", "nn1_left_b": "–", "nn1_right_b": "–", "nn2_left_b": "–", "nn2_right_b": "–",
    "xi1": "–", "xi2": "–", "b": "–", "f_min": "–", "f_max": "–", "b_gamma": "–", "xi3": "–",
    "progress_leak": "–", "detour_leak": "–",
    "dwa_arc_points": "count", "dwa_nv": "count", "dwa_nw": "count", "dwa_heading_w": "–",
    "dwa_clearance_w": "–", "dwa_velocity_w": "–",
    "apf_eta": "m", "apf_zeta": "–", "apf_k_v": "m/s", "apf_k_w": "1/s",
    "vfh_bins": "count", "vfh_smooth": "count", "vfh_threshold": "–", "vfh_smax": "count", "vfh_k_w": "1/s",
    "orca_max_neighbors": "count",
    # tracker (eq. 17, the CFC, Tables 1-2)
    "v_r": "m/s", "k1": "1/s", "k2": "1/m²", "k3": "1/m", "v_lim": "m/s", "omega_lim": "rad/s",
    "kP": "N·m·s/m", "kD": "N·m·s/m", "tau_max": "N·m", "tau_n_max": "N·m",
    "delta_max": "–", "delta_min": "–", "lambda_init": "–", "lambda0": "–", "epsilon": "–", "eta": "–",
    "alpha": "–", "k_rbf": "–", "T_d": "steps or s (tracker.rbf.T_d_unit)", "T_W": "steps", "M": "steps",
    "r_threshold": "–", "first_width": "–", "max_centers": "count", "lms_rate": "–", "output_clip": "N·m",
    "cond_limit": "–", "v_scale": "m/s", "vdot_scale": "m/s²",
    "tracker.nmpc.horizon": "steps", "tracker.nmpc.every": "periods", "tracker.nmpc.q": "1/(m/s)²",
    "tracker.nmpc.r": "1/(N·m)²", "tracker.nmpc.max_iter": "count", "tracker.nmpc.tol": "–",
    "tracker.nmpc.substeps": "count", "tracker.nmpc.v_eps": "m/s",
    # log, budget
    "viz_every": "steps", "flush_every": "steps", "chunk_size": "bytes",
}


def param_unit(key: str) -> Optional[str]:
    """The unit of a dotted config key (``avoider.K`` -> ``m/s``), or None when navexp does not know it."""
    if key in PARAM_UNITS:
        return PARAM_UNITS[key]
    last = key.rsplit(".", 1)[-1]
    for suffix, unit in _SUFFIXES:
        if last.endswith(suffix) and len(last) > len(suffix):
            return unit
    # the longest dotted tail in the table (e.g. ``env.robot.m`` inside a longer key)
    parts = key.split(".")
    for i in range(1, len(parts)):
        tail = ".".join(parts[i:])
        if tail in PARAM_UNITS:
            return PARAM_UNITS[tail]
    return None


def param_label(key: str) -> str:
    """An axis label: ``avoider.K [m/s]``, ``tracker.rbf.M [steps]``, ``avoider.xi1 [–]``; a key navexp has no
    unit for (a user's own) says so instead of showing a bare name."""
    unit = param_unit(key)
    return f"{key} [{unit}]" if unit else f"{key} [unit unknown]"
