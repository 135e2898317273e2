"""``landing-jax simulate`` end to end on a short descent."""

import json

import numpy as np
from typer.testing import CliRunner

from landing_jax.cli import app


def test_simulate_writes_trajectory_summary_and_figures(tmp_path):
    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["simulate", "--out", str(out), "--seed", "3",
                                      "--set", "simulation.duration_s=1.0", "--set", "simulation.record_every=2"])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "landed" and summary["seed"] == 3
    td = summary["touchdown"]
    assert 0.2 < td["time_s"] < 1.0 and td["speed_mps"] > 0
    assert abs(np.hypot(td["x_m"], td["y_m"]) - td["radius_m"]) < 1e-7
    assert len(summary["final_relative_position"]) == 3
    assert summary["options"]["turbulence_coupling"] == "drag" and summary["dtype"] == "float32"
    with np.load(out / "trajectory.npz") as npz:
        traj = dict(npz)
    for key in ("t", "relative_position_m", "relative_velocity_mps", "quad_euler_rad", "desired_euler_rad",
                "vessel_euler_rad", "thrust_command_N", "thrust_N", "torque_command_Nm", "torque_Nm",
                "wind_force_N", "wind_torque_Nm", "mass_estimate_kg", "force_bound_estimate",
                "vessel_position_m"):
        assert key in traj
        assert traj[key].shape[0] == traj["t"].shape[0]
    assert np.allclose(np.diff(traj["t"]), 2 * 0.02)
    for name in summary["figures"]:
        assert (out / name).stat().st_size > 10_000
    assert len(summary["figures"]) == 6
    # the verdict: the [landing_criteria] limits at this touchdown (analysis.criteria.judge)
    from landing_jax.analysis.criteria import FAIL_REASONS

    assert isinstance(summary["safe"], bool) and summary["fail_reason"] in FAIL_REASONS
    inside = td["radius_m"] <= 0.45 and td["speed_mps"] <= 1.0
    assert summary["safe"] == (summary["fail_reason"] == "none")
    if not inside:
        assert summary["fail_reason"] in ("pad_radius", "vertical_speed")
    assert ("verdict: safe landing" if summary["safe"] else "verdict: not safe") in result.output
    assert f'"fail_reason": "{summary["fail_reason"]}"' in result.output
    # a used directory is refused (the old figures would sit beside a new summary), before anything runs
    again = CliRunner().invoke(app, ["simulate", "--out", str(out)])
    assert again.exit_code == 2
    assert again.output.strip().splitlines() == [
        f"error: --out '{out}' already holds {len(list(out.iterdir()))} file(s) (attitude.png, controls.png, "
        "estimates.png, ...); choose a new directory or remove it"]


def test_help_shows_flags_without_types_and_the_set_syntax():
    result = CliRunner().invoke(app, ["simulate", "--help"], terminal_width=200)
    assert result.exit_code == 0
    assert "<bool>" not in result.output
    assert "KEY=VALUE" in result.output and "repeat" in result.output


def test_config_show_and_reference_commands(tmp_path):
    shown = CliRunner().invoke(app, ["config", "show", "--set", "vessel.sea_state=5"])
    assert shown.exit_code == 0, shown.output
    assert "sea_state = 5  # (set)" in shown.output
    bad = CliRunner().invoke(app, ["config", "show", "--set", "vessel.wave_heading_deg=90"])
    assert bad.exit_code == 2 and "acts only under" in bad.output
    out = tmp_path / "config.md"
    for command in (["config", "reference", "--out", str(out)], ["config-reference", "--out", str(out)]):
        result = CliRunner().invoke(app, command)
        assert result.exit_code == 0, result.output
        from landing_jax.config_reference import reference_markdown

        assert out.read_text() == reference_markdown()


def test_envelope_says_before_running_when_no_cell_can_reach_the_level():
    from landing_jax.analysis.statistics import wilson_interval
    from landing_jax.cli import reachable_level, samples_for_level

    assert abs(reachable_level(32) - wilson_interval(32, 32)[0]) < 1e-12  # 0.893, the figure
    n = samples_for_level(0.95)
    assert wilson_interval(n, n)[0] >= 0.95 > wilson_interval(n - 1, n - 1)[0]
    result = CliRunner().invoke(app, ["envelope", "--axis", "wind.steady=0,0.5", "--samples", "32", "--dry-run"])
    assert result.exit_code == 0, result.output
    assert (f"warning: 32 samples per cell give a Wilson 95 % lower bound of at most 0.893 (all safe), below "
            f"--level 0.95: no cell can enter the envelope; --level 0.95 needs at least {n} samples per cell"
            in result.output)
    enough = CliRunner().invoke(app, ["envelope", "--axis", "wind.steady=0,0.5", "--samples", str(n), "--dry-run"])
    assert enough.exit_code == 0 and "warning" not in enough.output


def test_status_line_only_on_a_terminal(monkeypatch, capsys):
    import sys

    from landing_jax.cli import status_line

    monkeypatch.setattr(sys.stderr, "isatty", lambda: False, raising=False)
    status_line("compiling")
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    status_line("compiling")
    assert capsys.readouterr().err == "compiling\n"


def test_verdict_text_of_a_summary_and_an_envelope_row():
    from landing_jax.cli import verdict_text

    summary = {"safe": 10, "samples": 32, "p_safe": {"fraction": 10 / 32, "ci95": [0.18, 0.48]},
               "fail_reasons": {"none": 10, "deck_inclination": 22, "pad_radius": 0}}
    assert verdict_text(summary) == ("P(safe) 0.312 [0.180, 0.480] (10/32 safe, Wilson 95 %); leading fail reason: "
                                     "deck_inclination (22)")
    row = {"safe": 32, "samples": 32, "p_safe": 1.0, "p_safe_lo": 0.893, "p_safe_hi": 1.0, "n_pad_radius": 0}
    assert verdict_text(row).endswith("no sample failed")
