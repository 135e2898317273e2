"""`landing-jax reproduce`: one row and a verdict per claim of the paper, option effects, figures, provenance."""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from landing_jax import config as cfg
from landing_jax import reproduce as rp
from landing_jax.cli import app

ROOT = Path(__file__).resolve().parents[1]

# The claims of MODEL_NOTES, last section ("The paper's claims to compare against (Section 5)").
MODEL_NOTES_CLAIMS = {
    "rpc_position": ("RPC", "x, y", "0.5 m", "15 s"),
    "rpc_attitude": ("RPC", "attitude", "3 s"),
    "rac_convergence": ("RAC", "altitude", "attitude", "1 s"),
    "rac_landing_error": ("x = -0.12 m", "y = -0.09 m"),
    "fig8_w1_ss2": ("Wind condition 1 / sea state 2", "R = 0.2 m"),
    "fig8_harder": ("Wind condition 2 / sea state 2", "sea state 6", "R = 0.45 m", "larger scatter"),
    "fig8_wdae": ("WDAE", "further off"),
}


@pytest.fixture(scope="module")
def small_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "report"
    result = CliRunner().invoke(app, ["reproduce", "--samples", "8", "--out", str(out), "--seed", "0",
                                      "--no-progress"])
    assert result.exit_code == 0, result.output
    return out, json.loads((out / "report.json").read_text()), result.output


def test_every_claim_has_one_row_with_a_verdict_and_a_reason(small_report):
    out, report, output = small_report
    rows = report["claims"]
    assert [r["id"] for r in rows] == list(MODEL_NOTES_CLAIMS)
    markdown = (out / "report.md").read_text()
    for row in rows:
        assert row["verdict"] in {"reproduced", "partly", "not reproduced"}
        assert row["reason"].strip() and row["measured"].strip() and row["rule"].strip()
        for word in MODEL_NOTES_CLAIMS[row["id"]]:
            assert word in row["claim"], (row["id"], word)
        table_rows = [ln for ln in markdown.splitlines() if ln.startswith("| ") and row["claim"] in ln]
        assert len(table_rows) == 1 and f"**{row['verdict']}**" in table_rows[0]
        assert f"{row['verdict']:15s} {row['id']}" in output
    # the single-run claims rest on several recorded runs, with intervals
    numbers = {r["id"]: r["numbers"] for r in rows}
    assert numbers["rpc_attitude"]["attitude"]["n"] == 8
    assert numbers["rac_convergence"]["touchdown"]["median_s"] < 1.0
    assert "within_claim_ci95" in numbers["rpc_position"]["position"]


def test_option_effects_table_has_the_three_paper_literal_options(small_report):
    out, report, _ = small_report
    effects = report["option_effects"]
    assert {r["option"] for r in effects} == {"default", "turbulence_coupling", "wave_amplitude", "zero_mean_rates"}
    for option in ("default", "turbulence_coupling", "wave_amplitude", "zero_mean_rates"):
        assert sorted(r["start"] for r in effects if r["option"] == option) == ["hover", "mission"]
    for r in effects:
        assert r["samples"] == 8 and r["landed"] + r["no_touchdown"] + r["diverged"] == 8
        assert len(r["within_0.45"]["ci95"]) == 2
    assert set(report["option_summary"]) == {"turbulence_coupling", "wave_amplitude", "zero_mean_rates"}
    markdown = (out / "report.md").read_text()
    for text in ('`turbulence_coupling = "force"`', '`wave_amplitude = "acceleration"`', "`zero_mean_rates = false`"):
        assert markdown.count(f"| {text} |") == 2
    study = json.loads((out / "options" / "summary.json").read_text())
    options = {name: c["options"] for name, c in study["configs"].items()}
    assert options["w1_ss2_force"]["turbulence_coupling"] == "force"
    assert options["mission_w1_ss2_zero_rates"]["zero_mean_rates"] is False


def test_figures_provenance_and_no_chunks(small_report):
    out, report, _ = small_report
    markdown = (out / "report.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", markdown)
    assert links and all((out / link).stat().st_size > 10_000 for link in links)
    for name in ("trajectory", "relative_position", "attitude", "controls", "wind", "estimates"):
        assert f"rpc/{name}.png" in links and f"rac/{name}.png" in links  # Figs. 3-7
    for name in ("scatter_w1_ss2", "scatter_w2_ss2", "scatter_w1_ss6", "wdae_comparison"):
        assert f"fig8/{name}.png" in links  # Fig. 8
    assert all((out / f).exists() for f in report["figures"])
    assert not list(out.rglob("chunks")) and not list(out.rglob("sweep.json")) and not list(out.glob(".*work"))
    p = report["provenance"]
    for key in ("landing_jax_version", "jax_version", "numpy_version", "dtype", "dt_s", "config_hashes", "git"):
        assert key in p
    assert report["seed"] == 0 and "--samples 8 --seed 0" in report["command"] and report["command"] in markdown
    for path in report["config_files"]:  # every config is written and loads back
        if path.endswith(("fig8.toml", "options.toml")):
            continue
        assert cfg.config_hash(cfg.load_config(out / path)) == p["config_hashes"][Path(path).stem]
    assert (out / "report.html").read_text().count("<table>") == 3


def test_rpc_config_is_the_shipped_section_5_1_file():
    shipped = cfg.load_config(ROOT / "configs/paper/rpc_sea_state_2.toml")
    assert cfg.load_config(None, rp.RPC_OVERRIDES) == shipped
    for condition, overrides in ((1, ()), (2, rp.WIND2_OVERRIDES)):  # the default is wind condition 1
        paper, ours = cfg.load_config(None, [f"wind.condition={condition}"]), cfg.load_config(None, overrides)
        assert (paper["wind"]["steady"], paper["wind"]["sigma"]) == (ours["wind"]["steady"], ours["wind"]["sigma"])


def test_rules_from_numbers():
    t = np.arange(5.0)
    assert rp.settling_time(t, np.array([0, 1, 0, 1, 1], bool)) == 3.0
    assert rp.settling_time(t, np.ones(5, bool)) == 0.0
    assert math.isinf(rp.settling_time(t, np.array([1, 1, 1, 1, 0], bool)))
    assert rp.quantile([1.0, 2.0, math.inf], 0.5) == 2.0 and math.isinf(rp.quantile([1.0, math.inf], 0.975))
    fast, slow = rp.summary_of_times([2.9, 3.0, 3.2], 3.0), rp.summary_of_times([5.5, 6.0], 3.0)
    never = rp.summary_of_times([math.inf, math.inf], 3.0)
    assert rp.time_rule(fast, fast, 3.0) == "reproduced"  # 97.5th percentile 3.19 s <= 3.3 s
    assert rp.time_rule(never, slow, 3.0) == "partly" and rp.time_rule(never, never, 3.0) == "not reproduced"
    assert rp.combine(["reproduced", "reproduced"]) == "reproduced"
    assert rp.combine(["reproduced", "not reproduced"]) == "partly"
    assert rp.combine(["not reproduced", "not reproduced"]) == "not reproduced"
    a = np.random.default_rng(0).normal(size=(200, 2))
    ratio, lo, hi = rp.paired_bootstrap(rp._scatter_ratio, 2 * a, a, seed=1)
    assert ratio == pytest.approx(2.0) and lo == pytest.approx(2.0) and hi == pytest.approx(2.0)
    assert set(rp.RULE_OF_CLAIM) == {c.id for c in rp.CLAIMS} == set(MODEL_NOTES_CLAIMS)


def test_bad_samples_is_one_line_exit_2(tmp_path):
    result = CliRunner().invoke(app, ["reproduce", "--samples", "0", "--out", str(tmp_path / "r")])
    assert result.exit_code == 2 and result.output.strip() == "error: --samples must be at least 1; got 0"
    target = tmp_path / "file"
    target.write_text("x")
    result = CliRunner().invoke(app, ["reproduce", "--samples", "1", "--out", str(target), "--no-progress"])
    assert result.exit_code == 2 and result.output.strip() == f"error: --out '{target}' is a file, not a directory"
