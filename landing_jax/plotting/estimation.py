"""The relative-state filter's estimation error with its 3-sigma band, per axis (``[sensing]``, issue 24)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from landing_jax.plotting import output


def estimation_error(traj: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(time (N,) s, position error (N, 3) m, velocity error (N, 3) m/s, std (N, 6))`` of a ``trajectory.npz``
    with ``estimate_*`` keys: the estimate minus the truth interpolated at the estimate's time
    ``estimate_time_s`` (the control instant it was made at)."""
    t, te = traj["t"], traj["estimate_time_s"]
    truth_p = np.stack([np.interp(te, t, traj["relative_position_m"][:, k]) for k in range(3)], axis=1)
    truth_v = np.stack([np.interp(te, t, traj["relative_velocity_mps"][:, k]) for k in range(3)], axis=1)
    std = np.concatenate([traj["estimate_relative_position_std_m"], traj["estimate_relative_velocity_std_mps"]], 1)
    return te, traj["estimate_relative_position_m"] - truth_p, traj["estimate_relative_velocity_mps"] - truth_v, std


def attitude_error(traj: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
    """``(error (N, 3) rad, std (N, 3) rad)`` of the attitude estimator's roll, pitch, yaw (``estimate_*_rad``)
    against the truth ``quad_euler_rad`` interpolated at ``estimate_time_s`` (the yaw error wrapped); None when
    the trajectory has no attitude estimate (``sensing.attitude = "true"``)."""
    if "estimate_roll_rad" not in traj:
        return None
    t, te = traj["t"], traj["estimate_time_s"]
    names = ("roll", "pitch", "yaw")
    truth = np.stack([np.interp(te, t, traj["quad_euler_rad"][:, k]) for k in range(3)], axis=1)
    est = np.stack([traj[f"estimate_{n}_rad"] for n in names], axis=1)
    err = est - truth
    err[:, 2] = np.mod(err[:, 2] + np.pi, 2 * np.pi) - np.pi
    return err, np.stack([traj[f"estimate_{n}_std_rad"] for n in names], axis=1)


def plot_estimation(traj: Mapping[str, np.ndarray], out_dir: str | Path, title: str = "",
                    fmt: str = output.DEFAULT_FORMAT, dpi: float = output.DEFAULT_DPI) -> Path:
    """Write ``estimation_error.<fmt>``: 2 x 3 panels, the error of the relative position (m) and velocity (m/s)
    estimate on x, y, z against time, each with its +-3 sigma band (the filter's own standard deviation); a third
    row of roll, pitch, yaw errors (rad) under ``sensing.attitude = "estimated"`` (``attitude_error``)."""
    output.check_format(fmt, dpi)
    te, ep, ev, std = estimation_error(traj)
    att = attitude_error(traj)
    rows = 2 if att is None else 3
    fig = Figure(figsize=(11, 2.75 * rows))
    if att is not None:
        for k, axis in enumerate(("roll", "pitch", "yaw")):
            ax = fig.add_subplot(rows, 3, 7 + k)
            s = 3 * att[1][:, k]
            ax.fill_between(te, -s, s, color="C0", alpha=0.2, lw=0)
            ax.plot(te, att[0][:, k], color="C3", lw=0.8)
            ax.axhline(0.0, color="0.5", lw=0.5)
            ax.set_title(f"attitude {axis}", fontsize=9)
            ax.set_xlabel("t (s)")
            ax.set_ylabel("estimate - truth (rad)")
    for row, (err, unit, name) in enumerate(((ep, "m", "position"), (ev, "m/s", "velocity"))):
        for k, axis in enumerate("xyz"):
            ax = fig.add_subplot(rows, 3, 3 * row + k + 1)
            s = 3 * std[:, 3 * row + k]
            ax.fill_between(te, -s, s, color="C0", alpha=0.2, lw=0, label="±3σ")
            ax.plot(te, err[:, k], color="C3", lw=0.8, label="error")
            ax.axhline(0.0, color="0.5", lw=0.5)
            ax.set_title(f"{name} {axis}", fontsize=9)
            ax.set_xlabel("t (s)")
            ax.set_ylabel(f"estimate - truth ({unit})")
            if row == 0 and k == 0:
                ax.legend(fontsize=8, loc="upper right")
    inside = np.mean(np.abs(np.concatenate([ep, ev], 1)) <= 3 * std)
    fig.suptitle(f"{title}: relative-state estimation error ({100 * inside:.1f} % of samples inside ±3σ)".lstrip(": "))
    fig.tight_layout()
    return output.save(fig, Path(out_dir) / "estimation_error", fmt, dpi)
