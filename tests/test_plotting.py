"""Tests for :mod:`landing_jax.plotting.trajectory` on a synthetic trajectory."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from landing_jax.plotting.trajectory import FIGURE_NAMES, REQUIRED_KEYS, plot_trajectory

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
EXPECTED_NAMES = (
    "trajectory.png",
    "relative_position.png",
    "attitude.png",
    "controls.png",
    "wind.png",
    "estimates.png",
)


def _vec(t: np.ndarray, amp: float, freq: float) -> np.ndarray:
    """(N, 3) sinusoids with per-axis phase offsets."""
    return amp * np.stack([np.sin(freq * t + k) for k in range(3)], axis=1)


def synthetic_trajectory(n: int = 200, t_end: float = 20.0) -> dict[str, np.ndarray]:
    """Sinusoidal trajectory with a RPC->RAC switch at 60 % and a touchdown.

    Returns a mapping with every key :func:`plot_trajectory` reads (plus a few
    it ignores), shapes (N,), (N, 3) or 0-d, SI units.
    """
    t = np.linspace(0.0, t_end, n)
    phase = (t >= 0.6 * t_end).astype(int)
    vessel = np.stack([1.5 * t, 0.5 * np.sin(0.3 * t), 0.2 * np.sin(0.8 * t)], axis=1)
    rel = np.stack(
        [2.0 * np.exp(-0.3 * t), -1.0 * np.exp(-0.3 * t), 0.5 + 2.0 * np.exp(-0.4 * t)],
        axis=1,
    )
    rel[phase == 1, 2] *= np.linspace(1.0, 0.0, int(phase.sum()))
    euler = _vec(t, 0.1, 1.0)
    thrust_cmd = 15.0 + 8.0 * np.sin(0.7 * t)
    torque_cmd = _vec(t, 0.4, 1.3)
    return {
        "t": t,
        "quad_position_m": vessel + rel,
        "quad_euler_rad": euler,
        "quad_velocity_body_mps": _vec(t, 1.0, 0.5),
        "quad_omega_body_radps": _vec(t, 0.2, 2.0),
        "vessel_position_m": vessel,
        "vessel_euler_rad": _vec(t, 0.05, 0.6),
        "vessel_velocity_body_mps": _vec(t, 0.3, 0.6),
        "vessel_omega_body_radps": _vec(t, 0.03, 0.6),
        "relative_position_m": rel,
        "relative_velocity_mps": np.gradient(rel, t, axis=0),
        "relative_euler_rad": euler - _vec(t, 0.05, 0.6),
        "desired_euler_rad": _vec(t - 0.2, 0.1, 1.0),
        "thrust_command_N": thrust_cmd,
        "thrust_N": np.clip(thrust_cmd, 2.0, 20.0),
        "torque_command_Nm": torque_cmd,
        "torque_Nm": np.clip(torque_cmd, -0.3, 0.3),
        "wind_force_N": 0.5 + _vec(t, 0.2, 3.0),
        "wind_torque_Nm": _vec(t, 0.02, 3.0),
        "mass_estimate_kg": 1.5 + 0.3 * (1.0 - np.exp(-0.5 * t)),
        "drag_estimate_N_s_per_m": 0.01 * (1.0 - np.exp(-(_vec(t, 1.0, 0.1) ** 2))),
        "rot_drag_estimate_N_m_s_per_rad": 0.001 + _vec(t, 1e-4, 0.4),
        "inertia_estimate_kg_m2": 0.02 + _vec(t, 2e-3, 0.2),
        "force_bound_estimate": 0.1 * np.log1p(t),
        "torque_bound_estimate": 0.01 * np.log1p(t),
        "phase": phase,
        "thrust_min_N": np.asarray(2.0),
        "thrust_max_N": np.asarray(20.0),
        "torque_max_Nm": np.asarray(0.3),
        "touchdown_time_s": np.asarray(0.95 * t_end),
        "relative_position_setpoint_m": np.array([0.0, 0.0, 0.5]),
    }


def _assert_pngs(paths: list[Path], out_dir: Path) -> None:
    assert [p.name for p in paths] == list(EXPECTED_NAMES)
    for name in EXPECTED_NAMES:
        path = out_dir / name
        assert path.is_file(), name
        with path.open("rb") as fh:
            assert fh.read(8) == PNG_SIGNATURE, name
        assert path.stat().st_size > 10_000, (name, path.stat().st_size)


def test_plot_trajectory_writes_six_pngs(tmp_path: Path) -> None:
    out_dir = tmp_path / "figs" / "rpc"  # nested and not yet existing
    paths = plot_trajectory(synthetic_trajectory(), out_dir, title="synthetic")
    assert FIGURE_NAMES == EXPECTED_NAMES
    _assert_pngs(paths, out_dir)


def test_plot_trajectory_without_optionals_or_switch(tmp_path: Path) -> None:
    traj = synthetic_trajectory(n=150)
    traj["phase"] = np.zeros_like(traj["phase"])
    traj["touchdown_time_s"] = np.asarray(np.nan)
    del traj["relative_position_setpoint_m"]
    _assert_pngs(plot_trajectory(traj, str(tmp_path)), tmp_path)


def test_plot_trajectory_does_not_touch_pyplot(tmp_path: Path) -> None:
    import matplotlib

    backend = matplotlib.get_backend()
    plot_trajectory(synthetic_trajectory(n=50), tmp_path)
    assert matplotlib.get_backend() == backend


@pytest.mark.parametrize("key", ["thrust_N", "phase", "torque_max_Nm"])
def test_missing_key_raises_keyerror_naming_it(tmp_path: Path, key: str) -> None:
    assert key in REQUIRED_KEYS
    traj = synthetic_trajectory(n=20)
    del traj[key]
    with pytest.raises(KeyError, match=key):
        plot_trajectory(traj, tmp_path)
    assert not any(tmp_path.iterdir())


def test_bad_shape_raises_valueerror(tmp_path: Path) -> None:
    traj = synthetic_trajectory(n=20)
    traj["torque_Nm"] = traj["torque_Nm"][:, :2]
    with pytest.raises(ValueError, match="torque_Nm"):
        plot_trajectory(traj, tmp_path)
