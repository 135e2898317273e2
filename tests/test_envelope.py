"""Safe-landing criteria and ``landing-jax envelope``.

- ``safe`` is exactly the conjunction of the four criteria on the recorded touchdown values (property
  test on random records); a sample that does not land is never safe; the geometry (deck inclination,
  drone-deck tilt) agrees with SciPy's rotations.
- An envelope's cells equal the single-scenario sweeps bit for bit; the chunk size does not change
  ``envelope.csv``; a ``kill -9`` + ``--resume`` gives the same ``envelope.csv``.
"""

from __future__ import annotations

import itertools
import math
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, cli_subprocess_env, stop_at_first_chunk
from scipy.spatial.transform import Rotation

from landing_jax.analysis import criteria as crit
from landing_jax.analysis import statistics
from landing_jax.montecarlo import envelope as env

LIMITS = crit.LandingCriteria(0.45, 1.0, 10.0, 3.5)


def test_safe_is_the_conjunction_of_the_criteria_on_random_records():
    rng = np.random.default_rng(7)
    n = 20000
    status = rng.choice(np.array(["landed", "no_touchdown", "diverged"], dtype=object), n, p=[0.8, 0.1, 0.1])
    radius = rng.uniform(0, 0.9, n)
    speed = rng.uniform(-0.5, 2.0, n)
    tilt = np.radians(rng.uniform(0, 20, n))
    incl = np.radians(rng.uniform(0, 7, n))
    for arr in (radius, speed, tilt, incl):  # some NaN records: a NaN breaks its criterion
        arr[rng.random(n) < 0.01] = np.nan
    safe, reason = crit.judge(status, radius, speed, tilt, incl, LIMITS)
    ok = [radius <= 0.45, speed <= 1.0, tilt <= math.radians(10.0), incl <= math.radians(3.5)]
    landed = status == "landed"
    np.testing.assert_array_equal(safe, landed & ok[0] & ok[1] & ok[2] & ok[3])
    assert not safe[~landed].any()
    for i in range(n):  # the first broken criterion, in the documented order
        if status[i] != "landed":
            assert reason[i] == ("not_landed" if status[i] == "no_touchdown" else "diverged")
        elif safe[i]:
            assert reason[i] == "none"
        else:
            assert reason[i] == crit.CRITERIA[[bool(o[i]) for o in ok].index(False)]
    assert set(reason) == set(crit.FAIL_REASONS)  # every reason occurs in this sample
    stats = statistics.safety_statistics(safe, reason)
    assert stats["safe"] == int(safe.sum()) and sum(stats["fail_reasons"].values()) == n
    lo, hi = stats["p_safe"]["ci95"]
    assert lo < stats["p_safe"]["fraction"] < hi


def test_tilt_and_inclination_against_scipy():
    rng = np.random.default_rng(3)
    quad = rng.uniform(-0.4, 0.4, (200, 3)) * np.array([1, 1, 8])
    deck = rng.uniform(-0.2, 0.2, (200, 3)) * np.array([1, 1, 15])
    # eq. (1): R_t = Rz(psi) Ry(theta) Rx(phi), intrinsic z-y'-x''
    z_quad = Rotation.from_euler("ZYX", quad[:, ::-1]).apply([0, 0, 1])
    z_deck = Rotation.from_euler("ZYX", deck[:, ::-1]).apply([0, 0, 1])
    expected_tilt = np.arccos(np.clip(np.sum(z_quad * z_deck, axis=1), -1, 1))
    np.testing.assert_allclose(crit.relative_tilt(quad, deck), expected_tilt, atol=1e-12)
    np.testing.assert_allclose(crit.deck_inclination(deck), np.arccos(z_deck[:, 2]), atol=1e-12)
    # pure roll or pitch: the inclination is the angle itself; a common yaw changes no tilt
    assert crit.deck_inclination(np.array([[0.05, 0.0, 2.0]]))[0] == pytest.approx(0.05)
    assert crit.relative_tilt(np.array([[0.1, 0.0, 1.0]]), np.array([[0.1, 0.0, 1.0]]))[0] == pytest.approx(0, abs=1e-7)


def test_figures_heat_maps_and_shol_polar(tmp_path):
    from landing_jax.plotting.envelope import plot_envelope

    rows = []
    for ss, wind, heading in itertools.product((2, 4, 6), (0.0, 1.0), (0.0, 45.0, 90.0, 135.0, 180.0)):
        p = max(0.0, 1.0 - 0.15 * ss * (1 + math.sin(math.radians(heading))) - 0.1 * wind)
        rows.append({"vessel.sea_state": ss, "wind.steady": wind, "vessel.wave_heading_deg": heading,
                     "p_safe": p, "p_safe_lo": max(0.0, p - 0.05), "p_safe_hi": min(1.0, p + 0.05)})
    axes = ["vessel.sea_state", "wind.steady", "vessel.wave_heading_deg"]
    paths = plot_envelope(rows, axes, 0.5, tmp_path)
    names = sorted(p.name for p in paths)
    assert names == sorted(["envelope_vessel.sea_state__wind.steady.png",
                            "envelope_vessel.sea_state__vessel.wave_heading_deg.png",
                            "envelope_wind.steady__vessel.wave_heading_deg.png", "shol_polar.png"])
    assert all(p.stat().st_size > 10_000 for p in paths)
    assert [p.name for p in plot_envelope(rows[:3], axes[:1], 0.5, tmp_path)] == []  # one value per axis
    one = [{"wind.steady": w, "p_safe": 1 - w / 3, "p_safe_lo": 0.9 - w / 3, "p_safe_hi": 1.0} for w in (0, 1, 2)]
    assert [p.name for p in plot_envelope(one, ["wind.steady"], 0.95, tmp_path)] == ["envelope_wind.steady.png"]


def test_axis_value_syntax():
    assert env.parse_axis("vessel.sea_state=1..4").values == (1, 2, 3, 4)
    assert env.parse_axis("wind.steady=0,0.5,1").values == (0.0, 0.5, 1.0)
    assert env.parse_axis("wind.steady=0:1:0.25").values == (0.0, 0.25, 0.5, 0.75, 1.0)
    assert env.parse_axis("wind.steady=0:1:0.3").values == (0.0, 0.3, 0.6, 0.9)  # stop is not on the grid
    assert env.parse_axis("wind.sigma=5").values == (5.0,)


# A small grid: RAC descents from hover, 1 s, sea state x steady wind.
BASE = """
[simulation]
duration_s = 1.0

[sweep]
samples = 80
chunk_size = 64
"""
AXES = ["vessel.sea_state=2,6", "wind.steady=0.5,1.5"]


def _envelope(tmp: Path, name: str, chunk: int, extra=()):
    from landing_jax.montecarlo.envelope import build_study, parse_axis, run_envelope

    config = tmp / "base.toml"
    config.write_text(BASE)
    axes = [parse_axis(a) for a in AXES]
    study = build_study(config, list(extra), axes, None, chunk)
    out = tmp / name
    run_envelope(study, axes, out, progress=False, plots=False)
    return out


@pytest.fixture(scope="module")
def envelopes(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("envelope")
    return tmp, _envelope(tmp, "chunk64", 64), _envelope(tmp, "chunk32", 32)


def test_envelope_cells_equal_single_scenario_sweeps(envelopes):
    from landing_jax.montecarlo.driver import read_landings_csv, run_sweep
    from landing_jax.montecarlo.study import load_study

    tmp, out, _ = envelopes
    table = read_landings_csv(out / "landings.csv")
    rows = env.read_envelope_csv(out / "envelope.csv")[1]
    assert len(rows) == 4 and all(r["samples"] == 80 for r in rows)
    for sea_state, wind in [(2, 0.5), (6, 1.5)]:
        study = load_study(tmp / "base.toml", [f"vessel.sea_state={sea_state}", f"wind.steady={wind}"])
        single = run_sweep(study, tmp / f"single_{sea_state}_{wind}", progress=False, plots=False)
        ref = read_landings_csv(tmp / f"single_{sea_state}_{wind}" / "landings.csv")
        cell = table["scenario"] == f"vessel.sea_state_{sea_state}__wind.steady_{wind!r}"
        assert cell.sum() == 80
        for column, values in ref.items():
            if column == "scenario":
                continue
            got = table[column][cell]
            if values.dtype.kind == "f":
                np.testing.assert_array_equal(got.view(np.int64), values.view(np.int64))  # bit for bit
            else:
                np.testing.assert_array_equal(got, values)
        # the envelope row is the single sweep's statistics
        s = single["scenarios"][study.scenarios[0].name]
        row = next(r for r in rows if r["vessel.sea_state"] == sea_state and r["wind.steady"] == wind)
        assert row["safe"] == s["safe"] and row["p_safe"] == s["p_safe"]["fraction"] and row["r95"] == s["r95"]
        # safe is the criteria applied to the recorded columns
        safe, reason = crit.safety_columns(ref, crit.LandingCriteria.from_config(study.scenarios[0].config)).values()
        np.testing.assert_array_equal(safe, ref["safe"])
        np.testing.assert_array_equal(reason, ref["fail_reason"])
    # common random numbers: sample i has the same wave phases in every cell
    phases = [table["wave_phase_heave"][table["scenario"] == name] for name in dict.fromkeys(table["scenario"])]
    assert all(np.array_equal(phases[0], p) for p in phases[1:])
    # the grid spans safe and unsafe cells (sea state 6 breaks the deck-inclination limit)
    assert {r["vessel.sea_state"] for r in rows if r["p_safe"] == 1.0} == {2.0}
    assert all(r["n_deck_inclination"] > 0 for r in rows if r["vessel.sea_state"] == 6)


def test_chunk_size_does_not_change_the_envelope(envelopes):
    _, a, b = envelopes
    assert (a / "envelope.csv").read_bytes() == (b / "envelope.csv").read_bytes()
    assert (a / "landings.csv").read_bytes() == (b / "landings.csv").read_bytes()


KILL_BASE = """
[simulation]
duration_s = 1.0
dt_s = 0.001
"""


def _command(config: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "landing_jax.cli", "envelope", str(config), "--axis", "vessel.sea_state=2,6",
            "--axis", "wind.steady=0.5,1.5", "--samples", "192", "--chunk-size", "64", "--out", str(out),
            "--no-progress", "--no-plots", *extra]


def test_killed_envelope_resumes_to_the_same_envelope_csv(tmp_path):
    config = tmp_path / "base.toml"
    config.write_text(KILL_BASE)
    environ = cli_subprocess_env(tmp_path / "jax_cache")
    reference = tmp_path / "reference"
    done = subprocess.run(_command(config, reference), cwd=ROOT, env=environ, capture_output=True, text=True,
                          timeout=400)
    assert done.returncode == 0, done.stderr
    out = tmp_path / "cut"
    stop_at_first_chunk(_command(config, out), out, environ, signal.SIGKILL, timeout=60)
    saved = len(list((out / "landings").glob("*/chunk_*.parquet")))
    assert 1 <= saved < 12 and not (out / "envelope.csv").exists()
    resumed = subprocess.run(_command(config, out, "--resume"), cwd=ROOT, env=environ, capture_output=True,
                             text=True, timeout=400)
    assert resumed.returncode == 0, resumed.stderr
    assert (out / "envelope.csv").read_bytes() == (reference / "envelope.csv").read_bytes()
    assert (out / "landings.csv").read_bytes() == (reference / "landings.csv").read_bytes()


def test_array_parameter_check_is_data_driven():
    from landing_jax import config as cfg

    base = cfg.load_config(None, ['simulation.mode="mission"', 'mission.descent_trigger="quiescence"'])
    # criteria (post-processing only), trigger thresholds and wind are array parameters: accepted
    env.check_array_parameters(base, [env.parse_axis("landing_criteria.max_deck_inclination_deg=2:6:1"),
                                      env.parse_axis("mission.quiescence_threshold=0.5,1,2"),
                                      env.parse_axis("wind.sigma=0,8,15")])
    # the horizon is not static for the engine (one executable, the longest horizon): accepted
    env.check_array_parameters(base, [env.parse_axis("simulation.duration_s=10,30")])
    with pytest.raises(cfg.ConfigError, match="changes the static setting 'dt'"):
        env.check_array_parameters(base, [env.parse_axis("simulation.dt_s=0.01,0.02")])
    # record_every is forced to 1 by the engine, so its cells would be identical: a silent no-op, refused
    with pytest.raises(cfg.ConfigError, match="give the engine the same parameters"):
        env.check_array_parameters(base, [env.parse_axis("simulation.record_every=1,2")])
    # a key that only an unselected model reads is refused, naming that model
    with pytest.raises(cfg.ConfigError, match='acts only under vessel.sea_model = "spectrum"'):
        env.check_array_parameters(base, [env.parse_axis("vessel.wave_heading_deg=0,90")])


def _paired_counts(rng, n, p_both, p_first_only, p_second_only):
    """One simulated 2 x 2 table of n pairs: (both, only_first, only_second, neither)."""
    cell = rng.choice(4, size=n, p=[p_both, p_first_only, p_second_only, 1 - p_both - p_first_only - p_second_only])
    return tuple(int(np.sum(cell == k)) for k in range(4))


@pytest.mark.parametrize("n, table", [(200, (0.80, 0.06, 0.02)), (1000, (0.93, 0.012, 0.008)),
                                      (80, (0.45, 0.10, 0.05))])
def test_paired_difference_interval_covers_the_true_difference(n, table):
    """Newcombe's paired interval (method 10) covers the true p_first - p_second in 95 % of simulated
    tables (Monte-Carlo error of the rate: 0.0034 at 4000 tables), is antisymmetric in the two arms,
    contains its estimate, and is narrower than the same marginals' interval for independent samples
    (phi = 0), the gain of common random numbers."""
    from landing_jax.analysis.statistics import paired_difference_interval, wilson_interval

    rng = np.random.default_rng(11)
    truth = table[1] - table[2]
    hits, widths, widths_independent = 0, [], []
    for _ in range(4000):
        a, b, c, d = _paired_counts(rng, n, *table)
        diff, lo, hi = paired_difference_interval(a, b, c, d)
        hits += lo <= truth <= hi
        assert lo <= diff <= hi and diff == pytest.approx((b - c) / n, abs=1e-15)
        swapped = paired_difference_interval(a, c, b, d)
        assert swapped == pytest.approx((-diff, -hi, -lo), abs=1e-12)
        widths.append(hi - lo)
        (l1, u1), (l2, u2) = wilson_interval(a + b, n), wilson_interval(a + c, n)
        p1, p2 = (a + b) / n, (a + c) / n
        widths_independent.append(math.hypot(p1 - l1, u2 - p2) + math.hypot(u1 - p1, p2 - l2))
    assert 0.93 <= hits / 4000 <= 0.97, hits / 4000
    assert np.mean(widths) < 0.9 * np.mean(widths_independent)


def test_paired_difference_interval_of_identical_verdicts_is_not_degenerate():
    """Every pair agrees (the same 970 safe samples in both envelopes): the difference is 0 and its interval
    contains 0 with a positive width (a Wald interval of the pair differences would be [0, 0])."""
    from landing_jax.analysis.statistics import paired_difference_interval

    diff, lo, hi = paired_difference_interval(970, 0, 0, 30)
    assert diff == 0.0 and lo < 0.0 < hi and hi - lo > 1e-3


def test_envelope_compare_counts_the_discordant_samples(envelopes, tmp_path):
    """``envelope-compare`` pairs the two envelopes sample by sample: the same envelope at two chunk sizes
    differs nowhere; after flipping known verdicts in one cell of a copy, the comparison counts exactly those
    samples, with the interval of ``paired_difference_interval``; mismatched grids are one-line errors."""
    import json
    import shutil

    import pyarrow.parquet as pq
    from typer.testing import CliRunner

    from landing_jax.analysis.statistics import paired_difference_interval
    from landing_jax.cli import app

    _, a, b = envelopes
    same = env.compare_envelopes(a, b)
    assert same["cells"] == 4 and same["cells_gained"] == same["cells_lost"] == 0
    assert all(r["diff"] == 0 and r["only_base_safe"] == r["only_other_safe"] == 0 and r["diff_lo"] < 0 < r["diff_hi"]
               for r in same["rows"])
    other = tmp_path / "flipped"
    shutil.copytree(b, other)
    cell = "vessel.sea_state_6__wind.steady_0.5"
    first = sorted((other / "landings" / f"scenario={cell}").glob("chunk_*.parquet"))[0]
    table = pq.read_table(first)
    safe = table.column("safe").to_numpy(zero_copy_only=False).copy()
    to_unsafe, to_safe = np.flatnonzero(safe)[:3], np.flatnonzero(~safe)[:2]
    assert to_unsafe.size == 3 and to_safe.size == 2  # sea state 6 has both verdicts in its first chunk
    safe[to_unsafe], safe[to_safe] = False, True
    pq.write_table(table.set_column(table.schema.get_field_index("safe"), "safe", [safe]), first)
    result = CliRunner().invoke(app, ["envelope-compare", str(a), str(other), "--out", str(tmp_path / "cmp")])
    assert result.exit_code == 0, result.output
    rows = json.loads((tmp_path / "cmp" / "comparison.json").read_text())["rows"]
    row = next(r for r in rows if r["vessel.sea_state"] == 6 and r["wind.steady"] == 0.5)
    assert (row["only_base_safe"], row["only_other_safe"]) == (3, 2)
    base_safe = next(r for r in same["rows"] if r["vessel.sea_state"] == 6 and r["wind.steady"] == 0.5)["p_base"] * 80
    both = round(base_safe) - 3
    assert (row["diff"], row["diff_lo"], row["diff_hi"]) == pytest.approx(
        paired_difference_interval(both, 2, 3, 80 - both - 5), abs=1e-15)
    assert all(r["only_base_safe"] == r["only_other_safe"] == 0 for r in rows if r is not row)
    assert (tmp_path / "cmp" / "difference_vessel.sea_state__wind.steady.png").stat().st_size > 0
    assert "| 6 | 0.5 |" in (tmp_path / "cmp" / "comparison.md").read_text()
    # a different seed is not a paired comparison; a directory without an envelope is not one at all
    meta = json.loads((other / "envelope.json").read_text())
    (other / "envelope.json").write_text(json.dumps({**meta, "seed": 1}))
    for args, message in (([str(a), str(other)], "differ in their seed"),
                          ([str(a), str(tmp_path)], "holds no envelope")):
        bad = CliRunner().invoke(app, ["envelope-compare", *args, "--no-plots"])
        assert bad.exit_code == 2 and message in bad.output and len(bad.output.strip().splitlines()) == 1, bad.output
