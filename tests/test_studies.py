"""The sensitivity and tuning studies: the robust tuner, the multi-scenario objective, the study's
sensitivities against `landing-jax sensitivity`, the tuned study file and the paired comparison."""

import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
from typer.testing import CliRunner

from landing_jax.analysis import sensitivity as sens
from landing_jax.analysis import studies, tuning
from landing_jax.cli import app
from landing_jax.montecarlo.study import load_study

STUDIES = Path(__file__).resolve().parents[1] / "configs" / "studies"
SHORT = ['simulation.dtype="float64"', "simulation.duration_s=1.0"]  # w1_ss2 hover descents, 50 steps


def test_tuner_halves_steps_into_a_non_finite_region_and_keeps_the_best():
    """J = sum (log p - log target)^2, undefined (NaN) for p_0 < 0.8: the optimum (p_0 = 0.5) lies past the
    'kink', so Adam keeps stepping into NaN; every step must be taken and no returned gain may be worse."""
    target = np.array([0.5, 2.0])

    def value_and_grad(values):
        v = np.asarray(values)
        if v[0] < 0.8:
            return np.nan, np.full(2, np.nan)
        return float(np.sum(np.log(v / target) ** 2)), 2 * np.log(v / target) / v

    steps = 25
    result = tuning.tune(value_and_grad, ["k1", "k2"], np.array([3.0, 1.0]), {}, steps, learning_rate=0.3)
    history = result["history"]
    assert [h["step"] for h in history] == list(range(steps + 1)) and result["stopped"] is None
    assert result["halvings"] > 0 and any(h["rejected"] for h in history)  # the NaN region was hit
    assert all(np.isfinite(h["objective"]) and h["gains"]["k1"] >= 0.8 for h in history)
    assert result["best"]["objective"] == min(h["objective"] for h in history) <= history[0]["objective"]
    assert result["best"]["gains"]["k1"] == pytest.approx(0.8, rel=0.02)  # pressed against the edge
    assert result["best"]["gains"]["k2"] == pytest.approx(2.0, rel=0.05)  # the free gain reaches its optimum


def test_tuner_stays_when_no_halving_is_finite():
    def value_and_grad(values):  # finite only at the start point
        v = np.asarray(values)
        if abs(v[0] - 2.0) > 1e-12:
            return np.nan, np.array([np.nan])
        return 1.0, np.array([1.0])

    result = tuning.tune(value_and_grad, ["k5"], np.array([2.0]), {}, 3, learning_rate=0.1, max_halvings=3)
    assert len(result["history"]) == 4 and result["stayed"] == 3 and result["halvings"] == 12
    assert all(h["gains"]["k5"] == 2.0 and h["stayed"] for h in result["history"][1:])
    assert result["best"] == {"objective": 1.0, "gains": {"k5": 2.0}, "step": 0}


def test_weighted_objective_combines_scenarios():
    parts = [("a", lambda v: (2.0 * v[0], np.array([2.0])), 1.0), ("b", lambda v: (v[0] ** 2, 2 * v), 3.0)]
    J, grad, each = tuning.weighted_objective(parts)(np.array([2.0]))
    assert J == pytest.approx((1 * 4.0 + 3 * 4.0) / 4) and grad == pytest.approx([(2.0 + 3 * 4.0) / 4])
    assert each == {"a": 4.0, "b": 4.0}


def test_tuner_crosses_a_kink_of_the_closed_loop():
    """Minimising the touchdown speed lowers k5 (s3 = z' + k5 z, eq. (36)) until the descent no longer
    touches down within the 1 s limit: the metric turns NaN there. The tuner must take every step, halve
    back from the NaN points and return a training objective no worse than the start's."""
    study = load_study(None, SHORT)
    spec = sens.MetricSpec("mean_touchdown_speed")
    steps = 8
    result = tuning.run_tuning(study.scenarios[0], ["k5"], spec, 4, 0, steps, learning_rate=0.3)
    history = result["history"]
    assert len(history) == steps + 1 and result["stopped"] is None
    assert result["halvings"] >= 1, [h["gains"] for h in history]  # it did cross into no-touchdown
    assert all(np.isfinite(h["objective"]) for h in history)
    assert result["best"]["objective"] <= history[0]["objective"]
    assert result["best"]["objective"] == min(h["objective"] for h in history)
    assert result["tuned"]["k5"] < 5.0 and result["all_iterates_stable"]


def test_study_sensitivities_equal_the_sensitivity_command(tmp_path):
    names = ["k5", "k6", "quadrotor.mass_kg", "vessel.wave_scale"]
    study = load_study(None, SHORT)
    single = load_study(None, SHORT)  # only w1_ss2 of the study
    single = type(study)(base=single.base, scenarios=single.scenarios[:1], samples=4, chunk_size=4, seed=0)
    result = studies.run_sensitivity_study(single, 4, names, metrics=("landing_cost",), check_count=2)
    run = CliRunner().invoke(app, ["sensitivity", "--params", ",".join(names), "--metric", "landing_cost",
                                   "--samples", "4", "--x64", "--set", "simulation.duration_s=1.0",
                                   "--out", str(tmp_path)])
    assert run.exit_code == 0, run.output
    cli = json.loads((tmp_path / "sensitivity.json").read_text())
    entry = result["scenarios"]["w1_ss2"]
    assert entry["values"]["landing_cost"] == pytest.approx(cli["value"], rel=1e-12)
    for label in cli["normalised"]:
        assert entry["normalised"]["landing_cost"][label] == pytest.approx(cli["normalised"][label], rel=1e-9), label
    assert abs(entry["normalised"]["landing_cost"]["vessel.wave_scale"]) > 1e-4  # the scale key does something
    check = entry["check"]
    assert check["max_relative_error"] < sens.CHECK_TOLERANCE["float64"]  # float64 Ridders finite differences
    assert check["fd_method"]["method"] == "ridders" and check["evaluations"] == 2 * 12 * len(check["parameters"])
    for p in check["parameters"]:  # the FD, its error estimate and its step are recorded
        assert 0 < check["fd_step"]["landing_cost"][p] <= 1e-4 * max(abs(entry["parameter_values"][p]), 1e-3)
        assert check["fd_error_estimate"]["landing_cost"][p] >= 0


def test_scale_parameters_multiply_their_leaf():
    from landing_jax.montecarlo import engine

    study = load_study(None, SHORT)
    params, _ = engine.scenario_model(study.scenarios[0], mode="rac")
    keys = ["vessel.wave_scale", "quadrotor.inertia_scale"]
    assert np.asarray(sens.get_values(params, keys)).tolist() == [1.0, 1.0]
    scaled = sens.with_values(params, keys, jnp.asarray([2.0, 0.5]))
    np.testing.assert_array_equal(np.asarray(scaled.vessel.wave_accel), 2.0 * np.asarray(params.vessel.wave_accel))
    np.testing.assert_array_equal(np.asarray(scaled.quad.inertia), 0.5 * np.asarray(params.quad.inertia))


def test_sea_scale_multiplies_the_spectral_amplitude_and_needs_a_spectral_sea():
    from landing_jax.config import ConfigError
    from landing_jax.montecarlo import engine

    spectral = load_study((STUDIES / "spectral_sensitivity.toml"), SHORT)
    params, _ = engine.scenario_model(spectral.scenarios[0], mode="rac")
    assert float(sens.get_values(params, ["vessel.sea_scale"])[0]) == 1.0
    scaled = sens.with_values(params, ["vessel.sea_scale"], jnp.asarray([1.5]))
    assert float(scaled.sea.amplitude) == 1.5 * float(params.sea.amplitude) > 0
    table2, _ = engine.scenario_model(load_study(None, SHORT).scenarios[0], mode="rac")
    with pytest.raises(ConfigError, match="'vessel.sea_scale' needs vessel.sea_model"):
        sens.get_values(table2, ["vessel.sea_scale"])


def test_study_parameters_follow_the_controllers_and_the_sea():
    from landing_jax.config import ConfigError

    paper = studies.study_parameters(load_study(None))
    assert paper == list(studies.STUDY_PARAMETERS) and "vessel.wave_scale" in paper
    spectral = studies.study_parameters(load_study(STUDIES / "spectral_sensitivity.toml"))
    assert spectral[:46] == paper[:46] and spectral[-1] == "vessel.sea_scale"
    pid = studies.study_parameters(load_study(STUDIES / "spectral_sensitivity_pid.toml"))
    assert "controller.pid.kp_vel_xy" in pid and not any(k.startswith("controller.r") for k in pid)
    assert pid[-7:] == [*studies.PHYSICAL[:-1], "vessel.sea_scale"]
    with pytest.raises(ConfigError, match="fly different controllers"):
        studies.study_parameters(load_study(STUDIES / "controllers_spectral.toml"))


def test_tuned_study_file_sets_the_gains_in_every_scenario(tmp_path):
    gains = {"controller.rpc.k1": 0.9, "controller.rac.k5": 4.25}
    path = tmp_path / "tuned.toml"
    path.write_text(tuning.tuned_study_text(None, gains, "header\nline two"))
    tuned, paper = load_study(path), load_study(None)
    assert [s.name for s in tuned.scenarios] == [s.name for s in paper.scenarios]
    assert (tuned.samples, tuned.chunk_size) == (paper.samples, paper.chunk_size)
    for a, b in zip(tuned.scenarios, paper.scenarios):
        assert a.config["controller"]["rpc"]["k1"] == 0.9 and a.config["controller"]["rac"]["k5"] == 4.25
        a.config["controller"]["rpc"]["k1"] = b.config["controller"]["rpc"]["k1"]
        a.config["controller"]["rac"]["k5"] = b.config["controller"]["rac"]["k5"]
        assert a.config == b.config, a.name  # nothing else changed


def _table(name, radius, speed):
    m = len(radius)
    return {"scenario": np.array([name] * m, dtype=object), "sample": np.arange(m),
            "status": np.array(["landed"] * m, dtype=object), "radius": radius, "touchdown_speed": speed}


def test_paired_comparison_of_two_sweeps():
    rng = np.random.default_rng(1)
    radius = rng.uniform(0.05, 0.4, 400)
    speed = rng.uniform(0.2, 0.4, 400)
    before, after = _table("s", radius, speed), _table("s", 0.5 * radius, speed + 0.05)
    cmp = studies.compare_sweeps(before, after, ["s"], seed=3)["s"]
    assert cmp["r50"]["difference"]["value"] == pytest.approx(-0.5 * np.percentile(radius, 50))
    lo, hi = cmp["speed_mean"]["difference"]["ci95"]
    assert lo == pytest.approx(0.05, abs=1e-12) and hi == pytest.approx(0.05, abs=1e-12)  # paired: no spread
    side = cmp["speed_mean"]["before"]["ci95"]
    assert side[1] - side[0] > 0.01  # one side alone carries the sampling spread
    assert cmp["within_0.2"]["after"]["value"] == pytest.approx(np.mean(0.5 * radius <= 0.2))
    checks = studies.requirement_checks({"s": cmp}, target_scenario="s")
    assert checks[0]["passed"] == (cmp["within_0.2"]["after"]["ci95"][0] >= 0.95)
    not_landed = dict(after, status=np.array(["landed"] * 399 + ["no_touchdown"], dtype=object))
    assert studies.compare_sweeps(before, not_landed, ["s"])["s"]["landed_after"] == 399


@pytest.mark.parametrize("args, message", [
    (["tune", "--weight", "w1_ss2"], "error: --weight must be NAME=NUMBER; got 'w1_ss2'"),
    (["tune", "--scenario", "w1_ss2", "--scenario", "w1_ss2"], "error: a scenario is given twice in --scenario"),
    (["tune", "--scenario", "nope"], "error: unknown scenario 'nope'"),
    (["tune", "--speed-ref", "0"], "error: --speed-ref must be positive; got 0.0"),
    (["tune", "--all-scenarios", "--scenario", "w1_ss2"], "error: --all-scenarios and --scenario are exclusive"),
    (["tune", "--scenario", "w1_ss2", "--weight", "w2_ss2=2"],
     "error: weight for unknown or unselected scenario 'w2_ss2'"),
    (["tune", "--scenario", "w1_ss2", "--weight", "w1_ss2=-1"],
     "error: weight of scenario 'w1_ss2' must be a positive number; got -1.0"),
    (["sensitivity-study", "--samples", "0"], "error: --samples must be at least 1; got 0"),
    (["sensitivity-study", "--params", "k66"], "error: unknown parameter 'k66'"),
    (["tuning-study", "--eval-samples", "1"], "error: --eval-samples must be at least 2; got 1"),
    (["tuning-study", "--params", "wind.sigma"], "error: tune only tunes controller gains"),
])
def test_bad_study_and_tune_options(args, message):
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    assert result.output.strip().splitlines()[-1].startswith(message), result.output
    assert "Traceback" not in result.output


@pytest.mark.parametrize("tuned_file, report_dir", [("fig8_tuned.toml", "tuning"),
                                                    ("fig8_tuned_attitude.toml", "tuning_attitude")])
def test_committed_tuned_study_is_the_paper_study_with_stable_tuned_gains(tuned_file, report_dir):
    from landing_jax.config import stability_violations

    root = Path(__file__).resolve().parents[1]
    tuned, paper = load_study(root / "configs/tuned" / tuned_file), load_study(None)
    report = json.loads((root / "docs/studies" / report_dir / "tuning_study.json").read_text())
    gains = report["tuning"]["tuned_gains"]
    assert [s.name for s in tuned.scenarios] == [s.name for s in paper.scenarios]
    assert (tuned.samples, tuned.seed) == (paper.samples, paper.seed)
    for a, b in zip(tuned.scenarios, paper.scenarios):
        assert stability_violations(a.config) == []
        for key, value in gains.items():
            section, leaf = key.rsplit(".", 1)
            node_a, node_b = a.config, b.config
            for part in section.split("."):
                node_a, node_b = node_a[part], node_b[part]
            assert node_a[leaf] == value
            node_a[leaf] = node_b[leaf]
        assert a.config == b.config, a.name  # only the tuned gains differ
    assert report["tuning"]["best"]["objective"] <= report["tuning"]["history"][0]["objective"]
    assert all(c["passed"] for c in report["checks"]), report["checks"]


def test_paired_comparison_reports_the_relative_attitude():
    rng = np.random.default_rng(2)
    m = 300
    tilt, yaw = rng.uniform(0.0, 0.05, m), rng.normal(0.0, 0.1, m)
    before = dict(_table("s", rng.uniform(0.05, 0.2, m), rng.uniform(0.2, 0.4, m)), rel_tilt=tilt, rel_yaw=yaw)
    after = dict(before, rel_tilt=2 * tilt, rel_yaw=yaw + 2 * np.pi)  # the same yaw one turn on: wrapped
    cmp = studies.compare_sweeps(before, after, ["s"], seed=1)["s"]
    assert cmp["tilt_median"]["before"]["value"] == pytest.approx(np.degrees(np.median(tilt)))
    assert cmp["tilt_p95"]["after"]["value"] == pytest.approx(np.degrees(np.percentile(2 * tilt, 95)))
    assert cmp["yaw_abs_median"]["after"]["value"] == pytest.approx(np.degrees(np.median(np.abs(yaw))))
    assert cmp["yaw_abs_median"]["difference"]["value"] == pytest.approx(0.0, abs=1e-9)
    no_attitude = studies.compare_sweeps(_table("s", tilt, tilt), _table("s", tilt, tilt), ["s"])["s"]
    assert np.isnan(no_attitude["tilt_median"]["before"]["value"])  # a table without the columns
