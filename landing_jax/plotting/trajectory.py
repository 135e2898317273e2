"""Trajectory plots for a quadrotor landing on a ship (paper Figs. 3-7).

:func:`plot_trajectory` turns a logged simulation (a mapping of NumPy arrays,
all SI units, inertial frame z-up, Euler angles roll-pitch-yaw) into six PNG
figures that mirror the paper's result figures:

``trajectory.png``
    3-D view and plan (x-y) view of the quadrotor and vessel paths (Figs. 3, 7).
``relative_position.png``
    Relative position, relative velocity and body angular rates (Fig. 4 left).
``attitude.png``
    Quadrotor attitude against the commanded attitude, plus the
    quadrotor-vessel relative attitude (Fig. 4 top right, Fig. 7 bottom left).
``controls.png``
    Thrust and torque commands against the saturated (applied) values with
    the actuator limits (Fig. 4 bottom right, Fig. 7 bottom right).
``wind.png``
    Body-frame wind force and torque disturbances (Figs. 5, 6 top).
``estimates.png``
    Adaptive parameter estimates and disturbance-bound estimates (Figs. 5, 6).

Only the object-oriented matplotlib API is used (``matplotlib.figure.Figure``
with an explicit ``FigureCanvasAgg``); pyplot's global state and
``matplotlib.use`` are never touched, so importing this module has no side
effect on the caller's backend.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from landing_jax.plotting import output

__all__ = ["FIGURE_NAMES", "REQUIRED_KEYS", "plot_trajectory"]

DPI = output.DEFAULT_DPI
"""Default resolution of the written PNG files, dots per inch."""

FIGURE_NAMES: tuple[str, ...] = (
    "trajectory.png",
    "relative_position.png",
    "attitude.png",
    "controls.png",
    "wind.png",
    "estimates.png",
)
"""File names written by :func:`plot_trajectory`, in order (``.png``: the suffix of the chosen format)."""

# key -> expected trailing shape after the leading time axis N
# (None marks a 0-d scalar that has no time axis).
_TIME_SERIES_SHAPES: dict[str, tuple[int, ...]] = {
    "t": (),
    "quad_position_m": (3,),
    "quad_euler_rad": (3,),
    "quad_omega_body_radps": (3,),
    "vessel_position_m": (3,),
    "vessel_omega_body_radps": (3,),
    "relative_position_m": (3,),
    "relative_velocity_mps": (3,),
    "relative_euler_rad": (3,),
    "desired_euler_rad": (3,),
    "thrust_command_N": (),
    "thrust_N": (),
    "torque_command_Nm": (3,),
    "torque_Nm": (3,),
    "wind_force_N": (3,),
    "wind_torque_Nm": (3,),
    "mass_estimate_kg": (),
    "drag_estimate_N_s_per_m": (3,),
    "rot_drag_estimate_N_m_s_per_rad": (3,),
    "inertia_estimate_kg_m2": (3,),
    "force_bound_estimate": (),
    "torque_bound_estimate": (),
    "phase": (),
}
_SCALAR_KEYS: tuple[str, ...] = ("thrust_min_N", "thrust_max_N", "torque_max_Nm")

REQUIRED_KEYS: tuple[str, ...] = (*_TIME_SERIES_SHAPES, *_SCALAR_KEYS)
"""Keys :func:`plot_trajectory` needs; a missing one raises ``KeyError``.

Other keys of the trajectory log (``quad_velocity_body_mps``,
``vessel_euler_rad``, ``vessel_velocity_body_mps``, ...) are accepted and
ignored.  Optional keys: ``touchdown_time_s`` (0-d, NaN if no touchdown) and
``relative_position_setpoint_m`` (shape (3,)).
"""

_XYZ = ("x", "y", "z")
_RPY = ("roll", "pitch", "yaw")
_COLORS = ("tab:red", "tab:green", "tab:blue")
_DESCENT_COLOR = "tab:orange"
_TOUCHDOWN_COLOR = "black"


# --------------------------------------------------------------------------
# input handling
# --------------------------------------------------------------------------
def _load(traj: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Validate ``traj`` and return float/int NumPy copies of the used keys.

    Raises:
        KeyError: a required key is missing (the message names the key).
        ValueError: an array has the wrong shape.
    """
    for key in REQUIRED_KEYS:
        if key not in traj:
            raise KeyError(f"trajectory is missing required key {key!r}")

    t = np.asarray(traj["t"], dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"'t' must have shape (N,) with N >= 2, got {t.shape}")
    n = t.shape[0]

    data: dict[str, np.ndarray] = {}
    for key, trailing in _TIME_SERIES_SHAPES.items():
        dtype = int if key == "phase" else float
        arr = np.asarray(traj[key], dtype=dtype)
        if arr.shape != (n, *trailing):
            raise ValueError(
                f"{key!r} must have shape {(n, *trailing)}, got {arr.shape}"
            )
        data[key] = arr

    for key in _SCALAR_KEYS:
        arr = np.asarray(traj[key], dtype=float)
        if key == "torque_max_Nm":
            # documented as a scalar; a per-axis (3,) limit is tolerated too
            try:
                arr = np.broadcast_to(arr, (3,)).copy()
            except ValueError as err:
                raise ValueError(
                    f"'torque_max_Nm' must be a scalar or (3,), got {arr.shape}"
                ) from err
        elif arr.size != 1:
            raise ValueError(f"{key!r} must be a scalar, got shape {arr.shape}")
        data[key] = arr.reshape(-1) if key == "torque_max_Nm" else arr.reshape(())

    touchdown = np.nan
    if "touchdown_time_s" in traj and traj["touchdown_time_s"] is not None:
        touchdown = float(np.asarray(traj["touchdown_time_s"], dtype=float).reshape(()))
    data["touchdown_time_s"] = np.asarray(touchdown)

    if (
        "relative_position_setpoint_m" in traj
        and traj["relative_position_setpoint_m"] is not None
    ):
        sp = np.asarray(traj["relative_position_setpoint_m"], dtype=float)
        if sp.shape != (3,):
            raise ValueError(
                f"'relative_position_setpoint_m' must have shape (3,), got {sp.shape}"
            )
        data["relative_position_setpoint_m"] = sp
    return data


def _touchdown(data: Mapping[str, np.ndarray]) -> float | None:
    """Touchdown time in s, or ``None`` when absent/NaN."""
    td = float(data["touchdown_time_s"])
    return td if np.isfinite(td) else None


# --------------------------------------------------------------------------
# shared decorations
# --------------------------------------------------------------------------
def _descent_intervals(t: np.ndarray, phase: np.ndarray) -> list[tuple[float, float]]:
    """Contiguous ``phase == 1`` runs as ``(t_start, t_end)`` pairs in s.

    Args:
        t: (N,) sample times, s.
        phase: (N,) int phase flags (0 approach/RPC, 1 descent/RAC).
    """
    mask = np.concatenate(([False], phase == 1, [False]))
    edges = np.flatnonzero(np.diff(mask.astype(np.int8)))
    starts, stops = edges[0::2], edges[1::2]  # stop is one past the run
    return [
        (float(t[a]), float(t[min(b, t.size - 1)]))
        for a, b in zip(starts, stops, strict=True)
    ]


def _switch_times(t: np.ndarray, phase: np.ndarray) -> list[float]:
    """Times (s) of approach -> descent switches (phase going 0 -> 1)."""
    idx = np.flatnonzero((phase[:-1] == 0) & (phase[1:] == 1)) + 1
    return [float(t[i]) for i in idx]


def _mark_time_axis(ax: Axes, data: Mapping[str, np.ndarray], label: bool) -> None:
    """Shade descent phases, mark phase switches and touchdown on a time plot.

    Args:
        ax: time-series axes (x axis is ``t`` in s).
        data: validated trajectory from :func:`_load`.
        label: attach legend labels (used on one axes per figure only).
    """
    t, phase = data["t"], data["phase"]
    for k, (a, b) in enumerate(_descent_intervals(t, phase)):
        ax.axvspan(
            a,
            b,
            color=_DESCENT_COLOR,
            alpha=0.12,
            lw=0,
            label="descent (RAC)" if label and k == 0 else None,
        )
    for k, ts in enumerate(_switch_times(t, phase)):
        ax.axvline(
            ts,
            color=_DESCENT_COLOR,
            ls="-.",
            lw=1.2,
            label="RPC→RAC switch" if label and k == 0 else None,
        )
    td = _touchdown(data)
    if td is not None:
        ax.axvline(
            td,
            color=_TOUCHDOWN_COLOR,
            ls=":",
            lw=1.2,
            label="touchdown" if label else None,
        )
    ax.set_xlim(t[0], t[-1])
    ax.grid(True, alpha=0.3)


def _new_figure(figsize: tuple[float, float]) -> Figure:
    """A pyplot-free figure attached to an Agg canvas."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def _suptitle(fig: Figure, what: str, title: str) -> None:
    """Figure title ``"<title> — <what>"`` (just ``what`` when title is empty)."""
    fig.suptitle(f"{title} — {what}" if title else what, fontsize=13)


def _save(fig: Figure, path: Path, fmt: str, dpi: float) -> Path:
    """Lay out, write ``fig`` to ``path`` as ``fmt`` at ``dpi`` (``output.save``), release it."""
    fig.tight_layout()
    return output.save(fig, path, fmt, dpi)


# --------------------------------------------------------------------------
# individual figures
# --------------------------------------------------------------------------
def _fig_trajectory(data: Mapping[str, np.ndarray], title: str) -> Figure:
    """3-D and plan views of quadrotor and vessel positions (m)."""
    quad, vessel = data["quad_position_m"], data["vessel_position_m"]
    t = data["t"]
    td = _touchdown(data)
    td_point = None
    if td is not None:
        td_point = np.array([np.interp(td, t, quad[:, i]) for i in range(3)])
    switches = _switch_times(t, data["phase"])
    sw_points = [
        np.array([np.interp(s, t, quad[:, i]) for i in range(3)]) for s in switches
    ]

    fig = _new_figure((14.0, 6.0))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)

    ax3.plot(
        quad[:, 0], quad[:, 1], quad[:, 2], color="tab:blue", lw=1.6, label="quadrotor"
    )
    ax3.plot(
        vessel[:, 0],
        vessel[:, 1],
        vessel[:, 2],
        color="tab:gray",
        lw=1.6,
        label="vessel",
    )
    for p, c, who in ((quad, "tab:blue", "quadrotor"), (vessel, "tab:gray", "vessel")):
        ax3.scatter(*p[0], color=c, marker="o", s=40, label=f"{who} start")
        ax3.scatter(*p[-1], color=c, marker="s", s=40, label=f"{who} end")
    for k, sp in enumerate(sw_points):
        ax3.scatter(
            *sp,
            color=_DESCENT_COLOR,
            marker="^",
            s=60,
            label="RPC→RAC switch" if k == 0 else None,
        )
    if td_point is not None:
        ax3.scatter(*td_point, color="tab:red", marker="*", s=160, label="touchdown")
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.set_title("3-D view")
    ax3.legend(loc="upper left", fontsize=8)

    ax2.plot(quad[:, 0], quad[:, 1], color="tab:blue", lw=1.6, label="quadrotor")
    ax2.plot(
        vessel[:, 0], vessel[:, 1], color="tab:gray", lw=1.6, ls="--", label="vessel"
    )
    for p, c, who in ((quad, "tab:blue", "quadrotor"), (vessel, "tab:gray", "vessel")):
        ax2.plot(*p[0, :2], color=c, marker="o", ls="none", ms=7, label=f"{who} start")
        ax2.plot(*p[-1, :2], color=c, marker="s", ls="none", ms=7, label=f"{who} end")
    for k, sp in enumerate(sw_points):
        ax2.plot(
            *sp[:2],
            color=_DESCENT_COLOR,
            marker="^",
            ls="none",
            ms=8,
            label="RPC→RAC switch" if k == 0 else None,
        )
    if td_point is not None:
        ax2.plot(
            *td_point[:2],
            color="tab:red",
            marker="*",
            ls="none",
            ms=14,
            label="touchdown",
        )
    ax2.set_xlabel("x [m]")
    ax2.set_ylabel("y [m]")
    ax2.set_title("plan view (x-y)")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.grid(True, alpha=0.3)
    ax2.legend(loc="best", fontsize=8)

    _suptitle(fig, "quadrotor and vessel trajectories", title)
    return fig


def _fig_relative_position(data: Mapping[str, np.ndarray], title: str) -> Figure:
    """Relative position (m), relative velocity (m/s), body rates (rad/s)."""
    t = data["t"]
    rel = data["relative_position_m"]
    setpoint = data.get("relative_position_setpoint_m")

    fig = _new_figure((14.0, 9.0))
    axes = fig.subplots(3, 2, sharex=True)
    for i in range(3):
        ax = axes[i, 0]
        ax.plot(t, rel[:, i], color=_COLORS[i], lw=1.5, label=f"relative {_XYZ[i]}")
        if setpoint is not None:
            ax.axhline(
                setpoint[i],
                color=_COLORS[i],
                ls="--",
                lw=1.0,
                label=f"setpoint {_XYZ[i]}",
            )
        ax.set_ylabel(f"relative {_XYZ[i]} [m]")
        _mark_time_axis(ax, data, label=(i == 0))
        ax.legend(loc="best", fontsize=8)
    axes[0, 0].set_title("relative position (quadrotor - vessel, inertial)")

    panels = (
        ("relative_velocity_mps", "relative velocity (inertial)", "v", "[m/s]"),
        ("quad_omega_body_radps", "quadrotor body angular rate", "ω", "[rad/s]"),
        ("vessel_omega_body_radps", "vessel body angular rate", "ω", "[rad/s]"),
    )
    for row, (key, name, sym, unit) in enumerate(panels):
        ax = axes[row, 1]
        for i in range(3):
            ax.plot(
                t, data[key][:, i], color=_COLORS[i], lw=1.3, label=f"{sym}_{_XYZ[i]}"
            )
        ax.set_title(name)
        ax.set_ylabel(f"{sym} {unit}")
        _mark_time_axis(ax, data, label=False)
        ax.legend(loc="best", fontsize=8, ncol=3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")

    _suptitle(fig, "relative motion and angular rates", title)
    return fig


def _fig_attitude(data: Mapping[str, np.ndarray], title: str) -> Figure:
    """Quadrotor vs desired roll/pitch/yaw and relative attitude, degrees."""
    t = data["t"]
    eul = np.rad2deg(data["quad_euler_rad"])
    des = np.rad2deg(data["desired_euler_rad"])
    rel = np.rad2deg(data["relative_euler_rad"])

    fig = _new_figure((14.0, 8.0))
    axes = fig.subplots(2, 2, sharex=True).ravel()
    for i in range(3):
        ax = axes[i]
        ax.plot(t, eul[:, i], color=_COLORS[i], lw=1.5, label=f"{_RPY[i]}")
        ax.plot(t, des[:, i], color="k", ls="--", lw=1.1, label=f"desired {_RPY[i]}")
        ax.set_title(f"quadrotor {_RPY[i]}")
        ax.set_ylabel(f"{_RPY[i]} [deg]")
        _mark_time_axis(ax, data, label=(i == 0))
        ax.legend(loc="best", fontsize=8)
    ax = axes[3]
    for i in range(3):
        ax.plot(t, rel[:, i], color=_COLORS[i], lw=1.3, label=f"relative {_RPY[i]}")
    ax.set_title("relative attitude (quadrotor vs vessel)")
    ax.set_ylabel("angle [deg]")
    _mark_time_axis(ax, data, label=False)
    ax.legend(loc="best", fontsize=8)
    for ax in axes[2:]:
        ax.set_xlabel("t [s]")

    _suptitle(fig, "attitude", title)
    return fig


def _fig_controls(data: Mapping[str, np.ndarray], title: str) -> Figure:
    """Thrust (N) and torques (N m): command vs saturated, with limits."""
    t = data["t"]
    tmax = data["torque_max_Nm"]

    fig = _new_figure((14.0, 8.0))
    axes = fig.subplots(2, 2, sharex=True).ravel()

    ax = axes[0]
    ax.plot(
        t, data["thrust_command_N"], color="tab:gray", ls="--", lw=1.1, label="command"
    )
    ax.plot(t, data["thrust_N"], color="tab:blue", lw=1.5, label="applied (saturated)")
    ax.axhline(
        float(data["thrust_min_N"]), color="tab:red", ls=":", lw=1.2, label="limits"
    )
    ax.axhline(float(data["thrust_max_N"]), color="tab:red", ls=":", lw=1.2)
    ax.set_title("total thrust")
    ax.set_ylabel("thrust [N]")
    _mark_time_axis(ax, data, label=True)
    ax.legend(loc="best", fontsize=8)

    for i in range(3):
        ax = axes[i + 1]
        ax.plot(
            t,
            data["torque_command_Nm"][:, i],
            color="tab:gray",
            ls="--",
            lw=1.1,
            label="command",
        )
        ax.plot(
            t,
            data["torque_Nm"][:, i],
            color=_COLORS[i],
            lw=1.5,
            label="applied (saturated)",
        )
        ax.axhline(float(tmax[i]), color="tab:red", ls=":", lw=1.2, label="limits")
        ax.axhline(-float(tmax[i]), color="tab:red", ls=":", lw=1.2)
        ax.set_title(f"torque τ_{_XYZ[i]} ({_RPY[i]})")
        ax.set_ylabel(f"τ_{_XYZ[i]} [N m]")
        _mark_time_axis(ax, data, label=False)
        ax.legend(loc="best", fontsize=8)
    for ax in axes[2:]:
        ax.set_xlabel("t [s]")

    _suptitle(fig, "control inputs", title)
    return fig


def _fig_wind(data: Mapping[str, np.ndarray], title: str) -> Figure:
    """Body-frame wind force (N) and torque (N m) components."""
    t = data["t"]
    fig = _new_figure((14.0, 5.5))
    axes = fig.subplots(1, 2, sharex=True)
    for ax, key, sym, unit, name in (
        (axes[0], "wind_force_N", "F", "[N]", "wind force (body frame)"),
        (axes[1], "wind_torque_Nm", "τ", "[N m]", "wind torque (body frame)"),
    ):
        for i in range(3):
            ax.plot(
                t, data[key][:, i], color=_COLORS[i], lw=1.0, label=f"{sym}_w,{_XYZ[i]}"
            )
        ax.set_title(name)
        ax.set_ylabel(f"{sym}_w {unit}")
        ax.set_xlabel("t [s]")
        _mark_time_axis(ax, data, label=ax is axes[0])
        ax.legend(loc="best", fontsize=8)
    _suptitle(fig, "wind disturbances", title)
    return fig


def _fig_estimates(data: Mapping[str, np.ndarray], title: str) -> Figure:
    """Adaptive parameter estimates and disturbance-bound estimates."""
    t = data["t"]
    fig = _new_figure((15.0, 8.0))
    axes = fig.subplots(2, 3, sharex=True).ravel()

    ax = axes[0]
    ax.plot(t, data["mass_estimate_kg"], color="tab:purple", lw=1.5, label="m̂")
    ax.set_title("mass estimate")
    ax.set_ylabel("m̂ [kg]")

    vector_panels = (
        (
            axes[1],
            "drag_estimate_N_s_per_m",
            "translational drag estimate",
            "k̂_t",
            "[N s/m]",
        ),
        (
            axes[2],
            "rot_drag_estimate_N_m_s_per_rad",
            "rotational drag estimate",
            "k̂_r",
            "[N m s/rad]",
        ),
        (axes[3], "inertia_estimate_kg_m2", "inertia estimate", "Ĵ", "[kg m²]"),
    )
    for ax, key, name, sym, unit in vector_panels:
        for i in range(3):
            ax.plot(
                t, data[key][:, i], color=_COLORS[i], lw=1.3, label=f"{sym}_{_XYZ[i]}"
            )
        ax.set_title(name)
        ax.set_ylabel(f"{sym} {unit}")

    axes[4].plot(
        t, data["force_bound_estimate"], color="tab:brown", lw=1.5, label="force bound"
    )
    axes[4].set_title("force disturbance bound estimate")
    axes[4].set_ylabel("bound [N]")
    axes[5].plot(
        t,
        data["torque_bound_estimate"],
        color="tab:olive",
        lw=1.5,
        label="torque bound",
    )
    axes[5].set_title("torque disturbance bound estimate")
    axes[5].set_ylabel("bound [N m]")

    for k, ax in enumerate(axes):
        _mark_time_axis(ax, data, label=(k == 0))
        ax.legend(loc="best", fontsize=8)
    for ax in axes[3:]:
        ax.set_xlabel("t [s]")

    _suptitle(fig, "parameter and disturbance-bound estimates", title)
    return fig


_BUILDERS = (
    _fig_trajectory,
    _fig_relative_position,
    _fig_attitude,
    _fig_controls,
    _fig_wind,
    _fig_estimates,
)


# --------------------------------------------------------------------------
# public entry point
# --------------------------------------------------------------------------
def plot_trajectory(
    traj: Mapping[str, np.ndarray],
    out_dir: str | Path,
    title: str = "",
    fmt: str = output.DEFAULT_FORMAT,
    dpi: float = output.DEFAULT_DPI,
) -> list[Path]:
    """Write the paper-style result figures of one simulated landing as ``fmt`` (png, svg, pdf) at ``dpi``.

    Args:
        traj: logged trajectory; arrays over N time samples, SI units,
            inertial frame z-up, Euler angles roll-pitch-yaw (rad):

            - ``t`` (N,) s
            - ``quad_position_m``, ``vessel_position_m`` (N, 3) m, inertial
            - ``quad_euler_rad``, ``desired_euler_rad``,
              ``relative_euler_rad`` (N, 3) rad
            - ``quad_omega_body_radps``, ``vessel_omega_body_radps`` (N, 3) rad/s
            - ``relative_position_m`` (N, 3) m, ``relative_velocity_mps``
              (N, 3) m/s (quadrotor minus vessel, inertial)
            - ``thrust_command_N``, ``thrust_N`` (N,) N;
              ``torque_command_Nm``, ``torque_Nm`` (N, 3) N m
            - ``wind_force_N`` (N, 3) N, ``wind_torque_Nm`` (N, 3) N m (body)
            - ``mass_estimate_kg`` (N,) kg, ``drag_estimate_N_s_per_m`` (N, 3),
              ``rot_drag_estimate_N_m_s_per_rad`` (N, 3),
              ``inertia_estimate_kg_m2`` (N, 3), ``force_bound_estimate`` (N,),
              ``torque_bound_estimate`` (N,)
            - ``phase`` (N,) int, 0 approach (RPC), 1 descent (RAC)
            - scalars ``thrust_min_N``, ``thrust_max_N`` (N) and
              ``torque_max_Nm`` (N m, symmetric limit; (3,) also accepted)
            - optional ``touchdown_time_s`` (scalar s, NaN if none) and
              ``relative_position_setpoint_m`` (3,) m.

            Extra keys (e.g. body-frame velocities, vessel attitude) are ignored.
        out_dir: directory for the figures; created (with parents) if missing.
        title: text prefixed to every figure's suptitle (e.g. ``"RPC"``).
        fmt: file format (``output.FORMATS``); dpi: resolution of png (default 120).

    Returns:
        Paths of the written files, in the order of :data:`FIGURE_NAMES`:
        ``trajectory.png``, ``relative_position.png``, ``attitude.png``,
        ``controls.png``, ``wind.png``, ``estimates.png`` (with the suffix of ``fmt``).

    Raises:
        KeyError: a required key (see :data:`REQUIRED_KEYS`) is missing; the
            message names it.
        ValueError: an array has an inconsistent shape.
    """
    output.check_format(fmt, dpi)
    data = _load(traj)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    for name, build in zip(FIGURE_NAMES, _BUILDERS, strict=True):
        paths.append(_save(build(data, title), out / name, fmt, dpi))
    return paths
