"""The landings dataset (Parquet, one file per chunk, partitioned by scenario), the streamed summary and the
computed plan (issue 16)."""

from __future__ import annotations

import time

import numpy as np
import pyarrow.parquet as pq
import pytest

from landing_jax.analysis.statistics import scenario_statistics
from landing_jax.montecarlo import driver, engine
from landing_jax.montecarlo.study import load_study


@pytest.fixture(scope="module")
def sweeps(study_path, tmp_path_factory):
    """The study with chunks of 16 (batches of 32) and of 8 (one batch shape: 32 as well)."""
    root = tmp_path_factory.mktemp("sweeps")
    out = {}
    for size in (16, 8):
        study = load_study(study_path, chunk_size=size)
        out[size] = (root / f"c{size}", study, driver.run_sweep(study, root / f"c{size}", progress=False,
                                                                plots=False))
    return out


def _equal(a, b):
    assert set(a) == set(b)
    for k in a:
        if a[k].dtype.kind == "f":
            np.testing.assert_array_equal(a[k], b[k])
        else:
            assert list(a[k]) == list(b[k]), k


def test_dataset_reads_back_the_in_memory_results(sweeps):
    out, study, _ = sweeps[16]
    files = sorted((out / "landings").glob("scenario=*/chunk_*.parquet"))
    assert [f.parent.name for f in files] == ["scenario=w1_ss2"] * 2 + ["scenario=w2_ss6"] * 2
    assert (out / "landings.csv").exists()  # 64 rows: below CSV_MAX_ROWS
    models = engine.group_models(study.scenarios)
    for scenario in study.scenarios:
        params, settings = models[scenario.name]
        idx = np.arange(study.samples, dtype=np.int32)
        outcome = engine.run_batch(params, settings, study.seed, idx, size=32)
        expected = engine.outcome_columns(outcome, scenario.name, idx,
                                          scenario.config["controller"]["rpc"]["position_setpoint_m"])
        expected = {k: (v.astype(str) if v.dtype == object else v) for k, v in expected.items()}
        got = driver._concat(list(driver.iter_scenario(out, study, scenario.name)))
        _equal(got, expected)
    # one table for any Parquet reader (Hive partitioning gives the scenario column)
    table = pq.read_table(out / "landings")
    assert table.num_rows == 64 and set(table.column_names) == set(engine.COLUMNS)
    csv = driver.read_landings_csv(out / "landings.csv")
    whole = driver.read_landings(out)
    for k in ("x", "y", "radius", "touchdown_time"):
        np.testing.assert_array_equal(csv[k], whole[k])


def test_chunk_size_does_not_change_a_landing(sweeps):
    (a, study_a, sa), (b, study_b, sb) = sweeps[16], sweeps[8]
    assert len(list((b / "landings").rglob("*.parquet"))) == 8
    for s in study_a.scenarios:
        _equal(driver._concat(list(driver.iter_scenario(a, study_a, s.name))),
               driver._concat(list(driver.iter_scenario(b, study_b, s.name))))
    assert (a / "landings.csv").read_bytes() == (b / "landings.csv").read_bytes()
    for name in sa["scenarios"]:  # the statistics (the configs differ: chunk_size)
        for key in ("samples", "landed", "mean_xy", "cov_xy", "r50", "r95", "r_max", "within", "hover_error_median"):
            assert sa["scenarios"][name][key] == sb["scenarios"][name][key], key


def test_streamed_statistics_match_the_in_memory_ones():
    rng = np.random.default_rng(1)
    n = 5000
    status = rng.choice(np.array(["landed", "diverged", "no_touchdown"]), n, p=[0.9, 0.05, 0.05])
    landed = status == "landed"
    x, y = np.where(landed, rng.normal(0, 0.1, n), np.nan), np.where(landed, rng.normal(0.02, 0.2, n), np.nan)
    cols = {"status": status, "x": x, "y": y, "radius": np.hypot(x, y),
            "touchdown_time": np.where(landed, rng.uniform(3, 4, n), np.nan),
            "touchdown_speed": np.where(landed, rng.uniform(0, 1, n), np.nan),
            "descent_time": np.where(rng.uniform(size=n) < 0.9, 1.0, np.nan), "hover_error": rng.uniform(0, 1, n),
            "descent_by_timeout": rng.uniform(size=n) < 0.1}
    cols["safe"] = landed & (rng.uniform(size=n) < 0.8)  # the [landing_criteria] verdict and its reasons
    cols["fail_reason"] = np.where(cols["safe"], "none", np.where(landed, rng.choice(
        np.array(["pad_radius", "vertical_speed", "deck_inclination"]), n), np.where(status == "diverged", "diverged",
                                                                                    "not_landed"))).astype(object)
    exact = scenario_statistics(cols)
    parts = [{k: v[i:i + 700] for k, v in cols.items()} for i in range(0, n, 700)]
    streamed = driver._streamed_statistics(lambda names: ({k: p[k] for k in names} for p in parts))
    assert streamed.keys() == exact.keys()
    for key, value in exact.items():
        if isinstance(value, (int, dict)) or key in ("r50", "r95", "r_max") or key.endswith("median"):
            assert streamed[key] == value, key  # counts, fractions, percentiles: identical
        else:
            np.testing.assert_allclose(np.asarray(streamed[key], float), np.asarray(value, float), rtol=1e-12)


def test_dry_run_of_1e8_samples_is_computed_and_streamed(tmp_path):
    study = load_study(None, samples=100_000_000)
    t0 = time.perf_counter()
    plan = driver.dry_run(study, tmp_path / "big")
    seconds = time.perf_counter() - t0
    assert seconds < 1.0, seconds
    chunks = driver.plan(study)
    assert plan["chunks"] == len(chunks) == len(study.scenarios) * -(-100_000_000 // study.chunk_size)
    assert chunks[len(chunks) - 1]["stop"] == 100_000_000 and not plan["landings_csv"]
    assert plan["estimate"]["peak_memory_mb"] < 2048


def test_damaged_parquet_chunk_is_rerun_and_said(sweeps, tmp_path, capsys):
    import shutil

    done, study, _ = sweeps[16]
    out = tmp_path / "damaged"
    shutil.copytree(done, out)
    (out / "summary.json").unlink()
    chunk = out / "landings" / "scenario=w1_ss2" / "chunk_000000.parquet"
    data = bytearray(chunk.read_bytes())
    data[len(data) // 2: len(data) // 2 + 64] = b"\x00" * 64  # inside the pages, footer intact
    chunk.write_bytes(bytes(data))
    summary = driver.run_sweep(study, out, resume=True, progress=False, plots=False)
    assert "damaged chunk landings/scenario=w1_ss2/chunk_000000.parquet: running it again" in capsys.readouterr().err
    assert summary["timing"]["chunks_run"] == 1
    assert summary["timing"]["chunks_damaged"] == ["landings/scenario=w1_ss2/chunk_000000.parquet"]
    assert (out / "landings.csv").read_bytes() == (done / "landings.csv").read_bytes()


def test_csv_only_below_the_threshold_or_on_request(sweeps, tmp_path, monkeypatch):
    import shutil

    done, study, _ = sweeps[16]
    out = tmp_path / "big"
    shutil.copytree(done, out)
    (out / "landings.csv").unlink()
    monkeypatch.setattr(driver, "CSV_MAX_ROWS", 63)  # this sweep has 64 rows: now "large"
    summary = driver.run_sweep(study, out, resume=True, progress=False, plots=False)
    assert summary["timing"]["chunks_run"] == 0 and summary["landings"]["csv"] is None
    assert not (out / "landings.csv").exists()
    summary = driver.run_sweep(study, out, resume=True, progress=False, plots=False, csv=True)
    assert summary["landings"]["csv"] == "landings.csv"
    assert (out / "landings.csv").read_bytes() == (done / "landings.csv").read_bytes()
