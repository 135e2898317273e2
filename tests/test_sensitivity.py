"""Gain sensitivities (jax.grad / jacfwd) against finite differences, and the gain tuner."""

import json

import jax.numpy as jnp
import numpy as np
import pytest
from typer.testing import CliRunner

from landing_jax import config as cfg
from landing_jax.analysis import sensitivity as sens
from landing_jax.analysis import tuning
from landing_jax.cli import app
from landing_jax.config import to_toml
from landing_jax.montecarlo import engine
from landing_jax.montecarlo.study import load_study

KEYS = [sens.resolve(n) for n in ("k5", "k6", "kc6", "k_n", "kappa3", "quadrotor.mass_kg")]


@pytest.fixture(scope="module")
def model():
    study = load_study(None, ['simulation.dtype="float64"', "simulation.duration_s=1.0"])
    scenario = study.scenarios[0]  # w1_ss2, hover start
    params, settings = engine.scenario_model(scenario, mode="rac")
    return scenario, params, settings


@pytest.fixture(scope="module")
def gradients(model):
    _, params, settings = model
    spec = sens.MetricSpec("mean_sq_radius")
    idx = np.arange(4)
    j_rev = sens.objective(params, settings, KEYS, spec, 0, idx, checkpointed=True, block=40)
    j_fwd = sens.objective(params, settings, KEYS, spec, 0, idx, checkpointed=False)
    values = sens.get_values(params, KEYS)
    rev_fn, _ = sens.gradient_fn(j_rev, j_fwd, len(KEYS), "reverse")
    value, rev = rev_fn(values)
    import jax

    forward = jax.jit(j_fwd)
    fd = sens.finite_differences(forward, np.asarray(values), 1e-5)
    return {"value": float(value), "reverse": np.asarray(rev), "fd": fd, "values": np.asarray(values),
            "j_fwd": j_fwd}


def test_reverse_mode_matches_central_differences(gradients):
    errors = sens.relative_errors(gradients["reverse"], gradients["fd"], gradients["values"])
    assert np.all(np.isfinite(gradients["reverse"]))
    assert errors.max() < 1e-5, dict(zip(KEYS, errors))  # measured ~1e-7
    np.testing.assert_allclose(gradients["reverse"][:2], gradients["fd"][:2], rtol=1e-6)
    assert gradients["reverse"][0] < 0  # faster descent (larger k5) drifts less in the wind


def test_forward_mode_equals_reverse_mode(gradients):
    import jax

    fwd = jax.jit(jax.jacfwd(gradients["j_fwd"]))(jnp.asarray(gradients["values"]))
    np.testing.assert_allclose(np.asarray(fwd), gradients["reverse"], rtol=1e-9, atol=1e-15)


def test_no_nan_gradients_for_every_metric(model):
    import jax

    from landing_jax.closed_loop import rollout

    _, params, settings = model
    keys = [sens.resolve("k6"), sens.resolve("k8")]

    def metrics(values):  # every metric of one vmapped batch, in one compiled function
        p = sens.with_values(params, keys, values)
        out = jax.vmap(lambda i: rollout(p, settings, jnp.uint32(0), i)[0])(jnp.arange(4, dtype=jnp.int32))
        return jnp.stack([sens.metric_value(out, sens.MetricSpec(name)) for name in sens.METRICS])

    value, grad = jax.jit(lambda v: (metrics(v), jax.jacfwd(metrics)(v)))(sens.get_values(params, keys))
    assert np.all(np.isfinite(np.asarray(value))) and np.all(np.isfinite(np.asarray(grad)))
    assert np.all(np.abs(np.asarray(grad)) > 0)  # every metric responds to both gains


def test_a_sample_that_does_not_land_is_reported_not_zeroed():
    study = load_study(None, ['simulation.dtype="float64"', "simulation.duration_s=0.2"])  # too short to land
    result = sens.run_sensitivity(study.scenarios[0], ["k6"], sens.MetricSpec("mean_sq_radius"), 2)
    assert result["non_finite"] == ["k6"] and not np.isfinite(result["value"])


def test_parameter_names_resolve():
    assert sens.resolve("k6") == "controller.rac.k6"
    assert sens.resolve("k_sigma") == "controller.rpc.k_sigma"
    assert sens.resolve("wind.sigma") == "wind.sigma"
    with pytest.raises(cfg.ConfigError, match="unknown parameter 'k66'"):
        sens.resolve("k66")


def test_projection_keeps_stability_conditions():
    fixed = {"kc5": 3.0, "kc6": 15.0, "kc7": 20.0, "kc8": 25.0}
    start = np.array([5.0, 25.0, 5.0, 35.0])
    names = ["k5", "k6", "k7", "k8"]

    def push_down(values):  # J = sum(p): the optimiser drives every gain down as fast as it can
        return jnp.sum(values), jnp.ones_like(values)

    result = tuning.tune(push_down, names, start, fixed, steps=60, learning_rate=0.3)
    for h in result["history"]:
        assert tuning.satisfies_conditions({**fixed, **h["gains"]}), h
    last = result["history"][-1]["gains"]
    assert last["k6"] == pytest.approx(1.05 * 3.0 / 2, rel=1e-6)  # pinned at the condition 2 k6 > kc5
    assert last["k8"] == pytest.approx(1.05 * 20.0 / 2, rel=1e-6)
    assert last["k5"] < 1.0  # unconstrained gains keep falling (but stay positive)
    assert not tuning.satisfies_conditions({"k6": 1.0, "kc5": 3.0})


def test_toml_writer_round_trip(tmp_path):
    config = cfg.default_config()
    path = tmp_path / "c.toml"
    path.write_text(to_toml(config, header="round trip"))
    assert cfg.load_config(path) == config


def _fixed_step(f, x, rel):
    h = rel * abs(x)
    return (f(x + h) - f(x - h)) / (2 * h)


def test_ridders_resolves_a_large_third_derivative():
    """f = sin(w x), w = 1e4, at x = 1: a central difference's error is (w h)^2 / 6 of f', 1.7e-3 at the old
    fixed relative step 1e-5 (above the 1e-4 tolerance); Ridders' tableau extrapolates it away."""
    w, x = 1e4, 1.0
    f = lambda v: np.sin(w * v)  # noqa: E731
    exact = w * np.cos(w * x)
    assert abs(_fixed_step(f, x, 1e-5) - exact) / abs(exact) > 1e-3  # the fixed step fails
    spec = sens.RIDDERS["float64"]
    d, err, step, order = sens.ridders(f, x, spec.initial_rel_step * x, spec.shrink, spec.rows)
    assert abs(d - exact) / abs(exact) < 1e-8  # measured 1.6e-10 (round-off of sin(1e4 x): ~1e-12 / h)
    assert err / abs(exact) < 1e-8
    assert order >= 1 and step < spec.initial_rel_step * x
    grad = np.array([exact])
    assert sens.relative_errors(grad, np.array([d]), np.array([x]))[0] < sens.CHECK_TOLERANCE["float64"]


def test_ridders_takes_the_local_branch_next_to_a_kink():
    """A kink 3e-6 (relative) from x, as a saturation or boundary layer of one Monte-Carlo sample: the
    derivative at x is that of the local branch; the old fixed step 1e-5 spans the kink, Ridders does not."""
    x, a, eps = 1.0, 3e-6, 0.05
    f = lambda v: v**2 + eps * np.abs(v - x - a) + 1e-3 * np.sin(3 * v)  # noqa: E731
    exact = 2 * x - eps + 3e-3 * np.cos(3 * x)
    assert abs(_fixed_step(f, x, 1e-5) - exact) / exact > 1e-2
    d, err, step, _ = sens.ridders(f, x, 1e-4)
    assert abs(d - exact) / exact < 1e-8 and step < a


def test_ridders_of_several_metrics_equals_each_alone():
    fs = [lambda v: np.exp(3 * v), lambda v: np.sin(1e4 * v) / 1e4]
    both = sens.ridders(lambda v: np.array([f(v) for f in fs]), 0.7, 1e-4)
    for m, f in enumerate(fs):
        alone = sens.ridders(f, 0.7, 1e-4)
        for k in range(4):
            assert both[k][m] == alone[k]
    np.testing.assert_allclose(both[0], [3 * np.exp(2.1), np.cos(7e3)], rtol=1e-9)


def test_ridders_differences_of_a_quadratic_form():
    a = np.array([[2.0, 0.5, 0.0], [0.5, 3.0, 1.0], [0.0, 1.0, 4.0]])
    values = np.array([0.3, -2.0, 5.0])  # |f| ~ 150: round-off eps |f| / h ~ 1e-9 at the first step
    d, err, step, _ = sens.ridders_differences(lambda v: 0.5 * v @ a @ v + np.sum(v**3), values,
                                               sens.RIDDERS["float64"])
    np.testing.assert_allclose(d, a @ values + 3 * values**2, rtol=1e-8)
    assert np.all(step <= sens.RIDDERS["float64"].initial_rel_step * np.maximum(np.abs(values), 1e-3))
    assert np.all(np.isfinite(err))


def test_check_fails_loudly_when_gradient_and_fd_disagree(monkeypatch, tmp_path):
    real = sens.ridders_differences

    def off(*a, **k):
        fd, *rest = real(*a, **k)
        return (fd * 1.1, *rest)

    monkeypatch.setattr(sens, "ridders_differences", off)
    result = CliRunner().invoke(app, ["sensitivity", "--params", "k5", "--samples", "2", "--x64", "--check",
                                      "--set", "simulation.duration_s=1.0", "--out", str(tmp_path)])
    assert result.exit_code == 1
    assert "error: gradient check failed: max relative error" in result.output
    written = json.loads((tmp_path / "sensitivity.json").read_text())
    assert written["max_relative_error"] > 0.05 and "finite_difference" in written
    assert written["fd_method"]["method"] == "ridders"
    assert written["fd_step"]["k5"] <= 1e-4 * 5.0 and written["fd_error_estimate"]["k5"] >= 0


def test_tune_end_to_end(tmp_path):
    out = tmp_path / "tune"
    result = CliRunner().invoke(app, ["tune", "--params", "k5,k6", "--steps", "3", "--samples", "4",
                                      "--test-samples", "32", "--set", "simulation.duration_s=1.0", "--out", str(out)])
    assert result.exit_code == 0, result.output
    report = json.loads((out / "tuning.json").read_text())
    assert report["all_iterates_stable"] and len(report["history"]) == 4
    objectives = [h["objective"] for h in report["history"]]
    assert report["best"]["objective"] == min(objectives) <= objectives[0]
    assert report["held_out_after"]["samples"] == 32
    study = load_study(out / "tuned.toml")  # sweep accepts the tuned gains
    assert study.scenarios[0].config["controller"]["rac"]["k6"] == pytest.approx(report["tuned"]["k6"])
    assert (out / "tuning_history.png").stat().st_size > 10_000


def test_landing_cost_attitude_term_is_off_by_default_and_adds_the_mean_squared_attitude():
    from types import SimpleNamespace

    from landing_jax.closed_loop import LANDED, Touchdown

    rng = np.random.default_rng(3)
    n = 5
    pos, vel = rng.normal(0, 0.1, (n, 3)), rng.normal(-0.3, 0.05, (n, 3))
    eul = rng.normal(0, 0.05, (n, 3))
    eul[0, 2] = 2 * np.pi - 0.1  # a yaw of -0.1 rad written as 2 pi - 0.1: wrapped
    td = Touchdown(jnp.zeros(n), jnp.asarray(pos), jnp.asarray(vel), jnp.asarray(eul), jnp.zeros((n, 3)))
    out = SimpleNamespace(touchdown=td, status=jnp.full(n, LANDED))
    base = np.mean(pos[:, 0] ** 2 + pos[:, 1] ** 2) / 0.2**2 + np.mean(vel[:, 2] ** 2) / 0.5**2
    assert float(sens.metric_value(out, sens.MetricSpec("landing_cost"))) == pytest.approx(base, rel=1e-6)
    yaw = eul[:, 2].copy()
    yaw[0] = -0.1
    att = np.mean(eul[:, 0] ** 2 + eul[:, 1] ** 2 + yaw**2) / np.radians(5.0) ** 2
    spec = sens.MetricSpec("landing_cost", attitude_weight=2.0, attitude_ref=float(np.radians(5.0)))
    assert float(sens.metric_value(out, spec)) == pytest.approx(base + 2.0 * att, rel=1e-6)
