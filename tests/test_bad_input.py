"""A corpus of bad inputs to the real command line: each is refused with exactly one ``error: ...`` line
that names the key and the problem, exit status 2, no traceback, and before anything is compiled."""

from __future__ import annotations

from pathlib import Path

import jax
import pytest
from typer.testing import CliRunner

from landing_jax.cli import app

SMALL = """
[simulation]
duration_s = 1.0

[sweep]
samples = 10
chunk_size = 4

[[scenarios]]
name = "a"
overrides = { "vessel.sea_state" = 2 }

[[scenarios]]
name = "b"
overrides = { "vessel.sea_state" = 6 }
"""

FILES = {
    "small.toml": SMALL,
    "unknown.toml": "[wind]\nsigmaa = 3\n",
    "misplaced.toml": "[simulation]\nsea_state = 6\n",
    "malformed.toml": "[wind\nsigma = 3\n",
    "bad_scenario.toml": SMALL.replace('"vessel.sea_state" = 6', '"wind.sigm" = 3'),
    "bad_scenario_value.toml": SMALL.replace('"vessel.sea_state" = 6', '"vessel.sea_state" = 9'),
    "duplicate.toml": SMALL.replace('name = "b"', 'name = "a"'),
    "scenario_samples.toml": SMALL.replace('"vessel.sea_state" = 6', '"sweep.samples" = 5'),
    "scenario_typo.toml": SMALL.replace("[[scenarios]]", "[[scenario]]"),
    "no_scenarios.toml": "scenarios = []\n",
    "condition_conflict.toml": "[wind]\ncondition = 2\nsteady = 0.5\n",
    "rao_bad.csv": "frequency_radps,heading_deg,dof,amplitude,phase_rad\n0.5,0,heave,1.0,0.0\n0.5,0,yaw,1.0,0.0\n",
    "rao_garbage.npz": "not a zip file",
}

GNSS = ["--set", "control.rate_hz=50", "--set", 'sensing.preset="gnss"', "--set"]  # the sensing rows' start

# (id, command line with {d} for the corpus directory, text the error line must contain)
CASES = [
    ("unknown-key", ["simulate", "--set", "wind.sigm=3"],
     "unknown config key 'wind.sigm' (did you mean 'wind.sigma'?)"),
    ("misplaced-key", ["simulate", "--set", "simulation.sigma=3"],
     "unknown config key 'simulation.sigma' (did you mean 'wind.sigma'?)"),
    ("unknown-key-in-file", ["simulate", "{d}/unknown.toml"],
     "unknown config key 'wind.sigmaa' (did you mean 'wind.sigma'?)"),
    ("misplaced-key-in-file", ["simulate", "{d}/misplaced.toml"],
     "unknown config key 'simulation.sea_state' (did you mean 'vessel.sea_state'?)"),
    ("string-for-number", ["simulate", "--set", "wind.sigma=abc"],
     "config key 'wind.sigma' must be a number, got string 'abc'"),
    ("float-for-int", ["simulate", "--set", "vessel.sea_state=2.5"],
     "config key 'vessel.sea_state' must be an integer"),
    ("list-length", ["simulate", "--set", "quadrotor.inertia_kg_m2=[1, 2]"],
     "config key 'quadrotor.inertia_kg_m2' must have 3 entries, got 2"),
    ("number-for-bool", ["simulate", "--set", "options.zero_mean_rates=1"],
     "config key 'options.zero_mean_rates' must be true or false"),
    ("value-for-table", ["simulate", "--set", "wind=3"], "config key 'wind' must be a table"),
    ("not-finite", ["simulate", "--set", "wind.sigma=inf"], "config key 'wind.sigma' must be finite"),
    ("unknown-choice", ["simulate", "--set", "simulation.mode=land"],
     "config key 'simulation.mode' must be one of rpc, rac, mission; got 'land'"),
    ("override-syntax", ["simulate", "--set", "wind.sigma"],
     "--set 'wind.sigma' must look like KEY=VALUE (did you mean --set wind.sigma=VALUE?)"),
    ("override-space", ["simulate", "--set", "vessel.sea_state", "5"],
     "--set 'vessel.sea_state' must look like KEY=VALUE (did you mean --set vessel.sea_state=5?)"),
    ("axis-space", ["envelope", "--axis", "vessel.sea_state", "1..8"],
     "--axis 'vessel.sea_state' must look like KEY=VALUES (did you mean --axis vessel.sea_state=1..8?)"),
    ("unread-key", ["simulate", "--set", "vessel.wave_heading_deg=90"],
     "config key 'vessel.wave_heading_deg' acts only under vessel.sea_model = \"spectrum\""),
    ("unread-axis", ["envelope", "--axis", "vessel.wave_heading_deg=0,90", "--samples", "4"],
     "axis 'vessel.wave_heading_deg' = 0.0: config key 'vessel.wave_heading_deg' acts only under"),
    ("command-key", ["simulate", "--set", "sweep.samples=5"],
     "config key 'sweep.samples' is read only by sweep and envelope, not by simulate"),
    ("plot-a-file", ["plot", "{d}/a_file"], "sweep directory '{d}/a_file' is a file, not a directory"),
    ("compare-a-file", ["envelope-compare", "{d}/a_file", "{d}"],
     "envelope directory '{d}/a_file' is a file, not a directory"),
    ("rao-out-a-dir", ["rao", "--out", "{d}"], "--out '{d}' is a directory, not a file"),
    ("reference-out-a-dir", ["config", "reference", "--out", "{d}"], "--out '{d}' is a directory, not a file"),
    ("tuned-config-a-dir", ["tuning-study", "--tuned-config", "{d}", "--out", "{d}/t"],
     "--tuned-config '{d}' is a directory, not a file"),
    ("zero-step", ["simulate", "--set", "simulation.dt_s=0"], "config key 'simulation.dt_s' must be positive; got 0"),
    ("negative-horizon", ["simulate", "--set", "simulation.duration_s=-1"],
     "config key 'simulation.duration_s' must be positive; got -1"),
    ("step-above-horizon", ["simulate", "--set", "simulation.duration_s=0.5", "--set", "simulation.dt_s=1"],
     "config key 'simulation.dt_s' (1.0 s) must not exceed simulation.duration_s (0.5 s)"),
    ("fraction-range", ["simulate", "--set", "dispersion.mass_fraction=1.5"],
     "config key 'dispersion.mass_fraction' must be in [0, 1); got 1.5"),
    ("samples-option-zero", ["sweep", "{d}/small.toml", "--samples", "0", "--out", "{d}/o1"],
     "--samples must be at least 1; got 0"),
    ("samples-key-zero", ["sweep", "{d}/small.toml", "--set", "sweep.samples=0", "--out", "{d}/o1"],
     "config key 'sweep.samples' must be at least 1; got 0"),
    ("chunk-option-zero", ["sweep", "{d}/small.toml", "--chunk-size", "0", "--out", "{d}/o1"],
     "--chunk-size must be at least 1; got 0"),
    ("chunk-key-negative", ["sweep", "{d}/small.toml", "--set", "sweep.chunk_size=-3", "--out", "{d}/o1"],
     "config key 'sweep.chunk_size' must be at least 1; got -3"),
    ("option-type", ["sweep", "{d}/small.toml", "--samples", "ten"], "Invalid value for '--samples'"),
    ("unknown-option", ["sweep", "{d}/small.toml", "--sampels", "3"], "No such option: --sampels"),
    ("unknown-sea-state", ["simulate", "--set", "vessel.sea_state=11"],
     "config key 'vessel.sea_state' must be a sea state in 1..8"),
    ("unknown-sea-state-spectrum", ["simulate", "--set", "vessel.sea_model=spectrum", "--set", "vessel.sea_state=9"],
     "config key 'vessel.sea_state' must be a sea state in 0..8 under vessel.sea_model = \"spectrum\"; got 9"),
    ("sea-state-0-table2", ["simulate", "--set", "vessel.sea_state=0"],
     "config key 'vessel.sea_state' must be a sea state in 1..8"),
    ("unknown-sea-model", ["simulate", "--set", "vessel.sea_model=jonswap"],
     "config key 'vessel.sea_model' must be one of table2, spectrum; got 'jonswap'"),
    ("negative-hs", ["simulate", "--set", "vessel.sea_model=spectrum", "--set", "vessel.significant_wave_height_m=-1"],
     "config key 'vessel.significant_wave_height_m' must be non-negative (0 = from vessel.sea_state); got -1.0"),
    ("heading-360", ["simulate", "--set", "vessel.wave_heading_deg=360"],
     "config key 'vessel.wave_heading_deg' must be in [0, 360) deg; got 360.0"),
    ("heading-negative", ["simulate", "--set", "vessel.wave_heading_deg=-10"],
     "config key 'vessel.wave_heading_deg' must be in [0, 360) deg; got -10.0"),
    ("zero-components", ["simulate", "--set", "vessel.sea_model=spectrum", "--set", "vessel.wave_components=0"],
     "config key 'vessel.wave_components' must be in 1..4096; got 0"),
    ("gamma-range", ["simulate", "--set", "vessel.jonswap_gamma=0.5"],
     "config key 'vessel.jonswap_gamma' must be in [1, 10] (1 = Pierson-Moskowitz); got 0.5"),
    ("rao-missing", ["simulate", "--set", "vessel.rao_file={d}/no_rao.npz"],
     "config key 'vessel.rao_file': {d}/no_rao.npz: no such operator file"),
    ("rao-bad-dof", ["simulate", "--set", "vessel.rao_file={d}/rao_bad.csv"],
     "config key 'vessel.rao_file': {d}/rao_bad.csv: data row 3: unknown dof 'yaw' (known: heave, roll, pitch)"),
    ("rao-not-npz", ["simulate", "--set", "vessel.rao_file={d}/rao_garbage.npz"],
     "config key 'vessel.rao_file': {d}/rao_garbage.npz: not a readable .npz file"),
    ("unknown-wind-condition", ["simulate", "--set", "wind.condition=3"],
     "config key 'wind.condition' must be 0 (explicit wind.steady and wind.sigma), 1 (steady 0.5, sigma 8) or 2"),
    ("wind-condition-conflict", ["simulate", "--set", "wind.condition=2", "--set", "wind.sigma=3"],
     "config key 'wind.sigma' = 3 conflicts with wind.condition = 2 (which sets wind.sigma = 15)"),
    ("wind-condition-conflict-in-file", ["simulate", "{d}/condition_conflict.toml"],
     "config key 'wind.steady' = 0.5 conflicts with wind.condition = 2"),
    ("thrust-excludes-hover", ["simulate", "--set", "saturation.thrust_max_N=10"],
     "config key 'saturation.thrust_max_N' bounds [-25.0, 10.0] N must contain the hover thrust 19.6 N"),
    ("thrust-bounds-order", ["simulate", "--set", "saturation.thrust_min_N=30"],
     "config key 'saturation.thrust_min_N' (30.0) must be below saturation.thrust_max_N (25.0)"),
    ("unstable-rac-gains", ["simulate", "--set", "controller.rac.k6=1"],
     "config key 'controller.rac.k6' breaks the stability condition 2 k6 > kc5 of Theorem 2"),
    ("unstable-rpc-gains-sweep", ["sweep", "{d}/small.toml", "--set", "controller.rpc.kc4=10",
                                 "--set", 'simulation.mode="mission"', "--out", "{d}/o1"],
     "scenario 'a': config key 'controller.rpc.kc4' breaks the stability condition 2 kc4 > kc3 + 1 of Theorem 1"),
    ("unknown-controller", ["simulate", "--set", "controller.approach=mpc"],
     "config key 'controller.approach' must be a registered controller (rpc, rac, pid, geometric"),
    ("controller-wrong-phase", ["simulate", "--set", "controller.descent=rpc"],
     "config key 'controller.descent' names controller 'rpc', which does not fly the descent"),
    ("gain-of-unselected-controller", ["simulate", "--set", "controller.pid.kp_rate=20"],
     "config key 'controller.pid.kp_rate' sets a gain of controller 'pid', which is not selected"),
    ("gain-of-unselected-controller-sweep", ["sweep", "{d}/small.toml", "--set", "controller.geometric.k_x=3"],
     "config key 'controller.geometric.k_x' sets a gain of controller 'geometric', which is not selected"),
    ("baseline-gain-out-of-range", ["simulate", "--set", "controller.descent=pid", "--set",
                                    "controller.pid.kp_rate=0"],
     "config key 'controller.pid.kp_rate' must be positive; got 0.0"),
    ("negative-attitude-weight", ["sensitivity", "--metric", "landing_cost", "--attitude-weight", "-1"],
     "--attitude-weight must be at least 0; got -1.0"),
    ("zero-attitude-ref", ["tune", "--attitude-ref", "0"], "--attitude-ref must be positive; got 0.0"),
    ("sea-scale-table2", ["sensitivity", "--params", "vessel.sea_scale", "--samples", "1"],
     "parameter 'vessel.sea_scale' needs vessel.sea_model = \"spectrum\""),
    ("missing-file", ["simulate", "{d}/no/such.toml"], "config file '{d}/no/such.toml' does not exist"),
    ("directory-as-config", ["sweep", "{d}"], "config file '{d}' is a directory"),
    ("malformed-toml", ["simulate", "{d}/malformed.toml"], "config file '{d}/malformed.toml' is not valid TOML"),
    ("binary-garbage", ["sweep", "{d}/garbage.toml"], "config file '{d}/garbage.toml' cannot be read"),
    ("bad-scenario-key", ["sweep", "{d}/bad_scenario.toml"],
     "study scenario 'b': unknown config key 'wind.sigm' (did you mean 'wind.sigma'?)"),
    ("bad-scenario-value", ["sweep", "{d}/bad_scenario_value.toml"],
     "study scenario 'b': config key 'vessel.sea_state' must be a sea state in 1..8"),
    ("duplicate-scenario", ["sweep", "{d}/duplicate.toml"], "study scenario name 'a' is used twice"),
    ("scenario-overrides-study-key", ["sweep", "{d}/scenario_samples.toml"],
     "study scenario 'b': key 'sweep.samples' applies to the whole study"),
    ("scenarios-typo", ["sweep", "{d}/scenario_typo.toml"],
     "unknown study key 'scenario' (did you mean '[[scenarios]]'?)"),
    ("no-scenarios", ["sweep", "{d}/no_scenarios.toml"], "study key 'scenarios' must be a non-empty array of tables"),
    ("out-holds-sweep", ["sweep", "{d}/small.toml", "--out", "{d}/held", "--no-progress"],
     "output directory '{d}/held' holds a sweep already; pass --resume"),
    ("resume-changed-config", ["sweep", "{d}/small.toml", "--out", "{d}/held", "--resume", "--set", "wind.sigma=3"],
     "cannot resume: the config differs from the sweep in '{d}/held'"),
    ("out-is-a-file", ["sweep", "{d}/small.toml", "--out", "{d}/small.toml"],
     "--out '{d}/small.toml' is a file, not a directory"),
    ("dry-run-validates", ["sweep", "{d}/small.toml", "--dry-run", "--set", "vessel.sea_state=0"],
     "config key 'vessel.sea_state' must be a sea state in 1..8"),
    ("dry-run-out-holds-sweep", ["sweep", "{d}/small.toml", "--dry-run", "--out", "{d}/held"],
     "holds a sweep already"),
    ("ray-unreachable", ["sweep", "{d}/small.toml", "--ray", "127.0.0.1:1", "--out", "{d}/o_ray"],
     "--ray: cannot reach a Ray cluster at '127.0.0.1:1'"),
    ("ray-bad-address", ["sweep", "{d}/small.toml", "--ray", "nowhere", "--out", "{d}/o_ray"],
     "--ray: 'nowhere' is not a cluster address (host:port, ray://host:port or 'auto')"),
    ("ray-and-distributed", ["sweep", "{d}/small.toml", "--ray", "local", "--distributed", "--out", "{d}/o_ray"],
     "--ray and --distributed are two ways to scale out; choose one"),
    ("plot-non-sweep-dir", ["plot", "{d}"], "'{d}' is not a sweep directory: summary.json is missing"),
    ("plot-damaged-sweep", ["plot", "{d}/damaged"], "cannot read the sweep in '{d}/damaged'"),
    # landing-jax envelope: bad axes (issue 13)
    ("envelope-unknown-axis", ["envelope", "--axis", "vessel.sea_sate=1..3", "--dry-run"],
     "unknown axis key 'vessel.sea_sate' (did you mean 'vessel.sea_state'?)"),
    ("envelope-empty-range", ["envelope", "--axis", "vessel.sea_state=5..3", "--dry-run"],
     "axis 'vessel.sea_state': range '5..3' is empty"),
    ("envelope-empty-step-range", ["envelope", "--axis", "wind.steady=2:1:0.5", "--dry-run"],
     "axis 'wind.steady': range '2:1:0.5' is empty"),
    ("envelope-non-numeric", ["envelope", "--axis", "wind.steady=0,abc", "--dry-run"],
     "axis 'wind.steady': value 'abc' is not a number"),
    ("envelope-recompile-key", ["envelope", "--axis", "simulation.dt_s=0.01,0.02", "--dry-run"],
     "axis 'simulation.dt_s' is not an array parameter: simulation.dt_s = 0.01 changes the static setting 'dt'"),
    ("envelope-string-key", ["envelope", "--axis", "mission.descent_trigger=1,2", "--dry-run"],
     "axis 'mission.descent_trigger' is a string, not a numeric key"),
    ("envelope-bad-cell-value", ["envelope", "--axis", "vessel.sea_state=0..8", "--dry-run"],
     "axis 'vessel.sea_state' = 0: config key 'vessel.sea_state' must be a sea state in 1..8"),
    ("envelope-max-samples", ["envelope", "--axis", "vessel.sea_state=1..8", "--axis", "wind.steady=0:2:0.5",
                              "--samples", "1000", "--max-samples", "39999", "--dry-run"],
     "envelope of 40 cells x 1000 samples = 40000 samples is above --max-samples 39999"),
    ("envelope-no-axis", ["envelope", "--dry-run"], "envelope needs at least one --axis KEY=VALUES"),
    ("envelope-seed-axis", ["envelope", "--axis", "simulation.seed=1,2", "--dry-run"],
     "axis 'simulation.seed' applies to the whole study"),
    ("envelope-level", ["envelope", "--axis", "wind.steady=0,1", "--level", "1.5", "--dry-run"],
     "--level must be between 0 and 1; got 1.5"),
    ("bad-criterion", ["simulate", "--set", "landing_criteria.pad_radius_m=-1"],
     "config key 'landing_criteria.pad_radius_m' must be positive; got -1"),
    ("bad-trigger", ["simulate", "--set", "mission.descent_trigger=calm"],
     "config key 'mission.descent_trigger' must be one of time, dwell, quiescence, predicted, oracle; got 'calm'"),
    # the look-ahead triggers (issue 27, docs/model/prediction.md)
    ("prediction-window-below-order", ["simulate", "--set", 'simulation.mode="mission"', "--set",
                                       'mission.descent_trigger="predicted"', "--set", "mission.prediction_window_s=10",
                                       "--set", "mission.prediction_horizon_s=5"],
     "config key 'mission.prediction_window_s' (10.0 s = 20 samples of 0.5 s) is too short for the model order "
     "mission.prediction_order = 8: it must hold at least 3 x 8 = 24 samples"),
    ("prediction-horizon-beyond-window", ["simulate", "--set", 'simulation.mode="mission"', "--set",
                                          'mission.descent_trigger="predicted"', "--set",
                                          "mission.prediction_horizon_s=40"],
     "config key 'mission.prediction_horizon_s' (40.0 s) must not exceed the window mission.prediction_window_s "
     "(30.0 s)"),
    ("prediction-negative-threshold", ["simulate", "--set", 'simulation.mode="mission"', "--set",
                                       'mission.descent_trigger="predicted"', "--set",
                                       "mission.quiescence_threshold=-1"],
     "config key 'mission.quiescence_threshold' must be positive; got -1"),
    ("prediction-interval-off-grid", ["simulate", "--set", 'simulation.mode="mission"', "--set",
                                      'mission.descent_trigger="oracle"', "--set",
                                      "mission.prediction_interval_s=0.33"],
     "config key 'mission.prediction_interval_s' (0.33 s) must be a whole number of simulation.dt_s steps (0.02 s)"),
    # [vehicle] and [control]: airframe.spec.vehicle_spec, called by config.validate (issue 23)
    ("wod-negative-speed", ["simulate", "--set", 'wind.model="airspeed"', "--set", "wind.speed_kt=-5"],
     "config key 'wind.speed_kt' must be non-negative (a wind-over-deck speed); got -5.0"),
    ("wod-direction-360", ["simulate", "--set", 'wind.model="airspeed"', "--set", "wind.relative_direction_deg=360"],
     "config key 'wind.relative_direction_deg' must be in [0, 360) deg; got 360.0"),
    ("wod-direction-negative", ["simulate", "--set", 'wind.model="airspeed"', "--set",
                                "wind.relative_direction_deg=-10"],
     "config key 'wind.relative_direction_deg' must be in [0, 360) deg; got -10.0"),
    ("wod-speed-twice", ["simulate", "--set", 'wind.model="airspeed"', "--set", "wind.speed_kt=10", "--set",
                         "wind.speed_mps=5"],
     "config key 'wind.speed_kt' acts only under wind.model = \"airspeed\" and wind.speed_mps = 0"),
    ("wod-key-under-paper-wind", ["simulate", "--set", "wind.speed_kt=10"],
     "config key 'wind.speed_kt' acts only under wind.model = \"airspeed\""),
    ("turbulence-under-paper-wind", ["simulate", "--set", "landing_criteria.turbulence=true"],
     "config key 'landing_criteria.turbulence' needs wind.model = \"airspeed\""),
    ("turbulence-limit-negative", ["simulate", "--set", 'wind.model="airspeed"', "--set",
                                   "landing_criteria.turbulence=true", "--set", "landing_criteria.max_sigma_w_mps=-1"],
     "config key 'landing_criteria.max_sigma_w_mps' must be positive; got -1.0"),
    ("airwake-sfs2", ["simulate", "--set", 'wind.model="airspeed"', "--set", 'airwake.model="sfs2"'],
     "config key 'airwake.model' \"sfs2\" is not available"),
    ("airwake-missing-coordinate", ["simulate", "--set", 'wind.model="airspeed"', "--set", 'airwake.model="table"',
                                    "--set", 'airwake.table="{d}/wake_nocoord.npz"'],
     "config key 'airwake.table' wake_nocoord.npz lacks y_m"),
    ("airwake-wrong-units", ["simulate", "--set", 'wind.model="airspeed"', "--set", 'airwake.model="table"',
                             "--set", 'airwake.table="{d}/wake_units.npz"'],
     "config key 'airwake.table' wake_units.npz: velocity_units is 'm/s'"),
    ("airwake-ship-speed", ["simulate", "--set", 'wind.model="airspeed"', "--set", 'airwake.model="table"',
                            "--set", 'airwake.table="{d}/wake_speed.npz"', "--set", "vessel.forward_speed_mps=8"],
     "config key 'vessel.forward_speed_mps' (8.0 m/s) lies outside the airwake table's ship speeds [0, 5] m/s"),
    ("airwake-angle-outside", ["simulate", "--set", 'wind.model="airspeed"', "--set", 'airwake.model="table"',
                               "--set", 'airwake.table="{d}/wake_speed.npz"', "--set",
                               "wind.relative_direction_deg=120"],
     "config key 'wind.relative_direction_deg' (120.0 deg) lies outside the airwake table's angles [0, 90] deg"),
    ("vehicle-unknown-preset", ["simulate", "--set", 'vehicle.preset="nope"'],
     "config key 'vehicle.preset' must be one of paper, iris; got 'nope'"),
    ("vehicle-rate-needs-step", ["simulate", "--set", 'vehicle.preset="iris"'],
     "config key 'control.rate_hz' (400 Hz, the iris preset's) needs a control period 1/rate_hz = 0.0025 s that "
     "is a whole number of plant steps, but simulation.dt_s = 0.02 s does not divide it: set simulation.dt_s"),
    ("vehicle-latency-steps", ["simulate", "--set", "control.rate_hz=50", "--set", "control.latency_s=0.03"],
     "config key 'control.latency_s' (0.03 s) is not a whole number of plant steps simulation.dt_s = 0.02 s"),
    ("vehicle-latency-horizon", ["simulate", "--set", "control.rate_hz=50", "--set", "control.latency_s=4"],
     "config key 'control.latency_s' (4 s) is beyond the horizon simulation.duration_s = 3 s"),
    ("vehicle-latency-continuous", ["simulate", "--set", "control.latency_s=0.04"],
     "config key 'control.latency_s' acts only under vehicle.preset != \"paper\", or control.rate_hz > 0 (here "
     "control.rate_hz = 0.0, vehicle.preset = \"paper\"), so it would change nothing"),
    ("vehicle-paper-gains-on-iris", ["simulate", "--set", 'vehicle.preset="iris"', "--set", "simulation.dt_s=0.0025"],
     "config key 'control.rate_hz' (400 Hz) samples the RAC attitude reaching law (controller.rac.k8 / the iris's "
     "inertia) mode, |lambda| = 1202 1/s, too slowly"),
    ("vehicle-x-without-arm", ["simulate", "--set", 'vehicle.preset="iris"', "--set", "simulation.dt_s=0.0025",
                               "--set", 'vehicle.layout="x"'],
     "config key 'vehicle.arm_length_m' must be positive under vehicle.layout = \"x\"; got 0.0"),
    ("vehicle-no-yaw", ["simulate", "--set", 'vehicle.preset="iris"', "--set", "simulation.dt_s=0.0025",
                        "--set", "vehicle.moment_coefficient_m=1e-30"],
     "config key 'vehicle.moment_coefficient_m' leaves the rotors no yaw torque (allocation matrix rank 3 < 4"),
    ("vehicle-negative-override", ["simulate", "--set", 'vehicle.preset="iris"', "--set", "simulation.dt_s=0.0025",
                                   "--set", "vehicle.time_constant_up_s=-0.01"],
     "config key 'vehicle.time_constant_up_s' must be non-negative (0 = the preset's value); got -0.01"),
    ("vehicle-override-under-paper", ["simulate", "--set", "vehicle.mass_kg=1"],
     "config key 'vehicle.mass_kg' acts only under vehicle.preset != \"paper\""),
    ("vehicle-saturation-under-iris", ["simulate", "--set", 'vehicle.preset="iris"', "--set", "simulation.dt_s=0.0025",
                                       "--set", "saturation.thrust_max_N=30"],
     "config key 'saturation.thrust_max_N' acts only under vehicle.preset = \"paper\""),
    # touchdown contact (issue 26, docs/model/contact.md): config.validate_contact and validity's step check
    ("contact-negative-stiffness", ["simulate", "--set", 'touchdown.model="contact"', "--set",
                                    "touchdown.stiffness_N_per_m=-1"],
     "config key 'touchdown.stiffness_N_per_m' must be positive; got -1.0"),
    ("contact-negative-damping", ["simulate", "--set", 'touchdown.model="contact"', "--set",
                                  "touchdown.damping_N_s_per_m=-3"],
     "config key 'touchdown.damping_N_s_per_m' must be non-negative; got -3.0"),
    ("contact-friction-range", ["simulate", "--set", 'touchdown.model="contact"', "--set", "touchdown.friction=2.5"],
     "config key 'touchdown.friction' must be in [0, 2]; got 2.5"),
    ("contact-no-support-polygon", ["simulate", "--set", 'touchdown.model="contact"',
                                    "--set", "touchdown.feet_x_m=[0.2, 0.2, 0.3, 0.3]",
                                    "--set", "touchdown.feet_y_m=[0.2, -0.2, 0.2, -0.2]",
                                    "--set", "touchdown.feet_z_m=[-0.05, -0.05, -0.05, -0.05]"],
     "config key 'touchdown.feet_x_m' with touchdown.feet_y_m: the feet do not form a support polygon around the "
     "centre of mass"),
    ("contact-foot-above", ["simulate", "--set", 'touchdown.model="contact"',
                            "--set", "touchdown.feet_x_m=[0.2, 0.2, -0.2, -0.2]",
                            "--set", "touchdown.feet_y_m=[0.2, -0.2, -0.2, 0.2]",
                            "--set", "touchdown.feet_z_m=[-0.05, -0.05, 0.05, -0.05]"],
     "config key 'touchdown.feet_z_m' must place every foot below the centre of mass"),
    ("contact-step-too-large", ["simulate", "--set", 'touchdown.model="contact"', "--set", "touchdown.substeps=1"],
     "config key 'touchdown.substeps' (1) is too few for simulation.dt_s (0.02 s) and the landing gear's contact "
     "stiffness"),
    ("contact-negative-substeps", ["simulate", "--set", 'touchdown.model="contact"', "--set", "touchdown.substeps=-2"],
     "config key 'touchdown.substeps' must be 0 (automatic) or a positive number of substeps; got -2"),
    ("contact-fractional-substeps", ["simulate", "--set", 'touchdown.model="contact"', "--set",
                                     "touchdown.substeps=2.5"],
     "config key 'touchdown.substeps' must be an integer"),
    # [sensing]: sensors.spec.sensing_spec, called by config.validate (issue 24)
    ("sensing-unknown-preset", ["simulate", "--set", 'sensing.preset="nope"'],
     "config key 'sensing.preset' must be one of perfect, rtk, gnss, vision; got 'nope'"),
    ("sensing-needs-discrete-control", ["simulate", "--set", 'sensing.preset="gnss"'],
     "config key 'sensing.preset' = 'gnss' needs the discrete controller"),
    ("sensing-negative-noise", ["simulate", *GNSS, "sensing.gnss_position_noise_m=-1"],
     "config key 'sensing.gnss_position_noise_m' must be non-negative (0 = the preset's value); got -1"),
    ("sensing-rate-above-control", ["simulate", *GNSS, "sensing.gnss_rate_hz=100"],
     "config key 'sensing.gnss_rate_hz' (100 Hz) is above the control rate 50 Hz"),
    ("sensing-delay-beyond-horizon", ["simulate", *GNSS, "sensing.gnss_delay_s=4"],
     "config key 'sensing.gnss_delay_s' (4 s) is beyond the horizon simulation.duration_s = 3 s"),
    ("sensing-dropout-one", ["simulate", "--set", "control.rate_hz=50", "--set", 'sensing.preset="vision"', "--set",
                             "sensing.marker_dropout_fraction=1"],
     "config key 'sensing.marker_dropout_fraction' must be below 1; got 1"),
    ("sensing-negative-mru-heave-noise", ["simulate", *GNSS, "sensing.mru_heave_noise_m=-0.1"],
     "config key 'sensing.mru_heave_noise_m' must be non-negative (0 = the preset's value); got -0.1"),
    ("sensing-negative-mru-rate-noise", ["simulate", *GNSS, "sensing.mru_rate_noise_radps=-1"],
     "config key 'sensing.mru_rate_noise_radps' must be non-negative (0 = the preset's value); got -1"),
    ("sensing-override-under-perfect", ["simulate", "--set", "sensing.gnss_rate_hz=5"],
     "config key 'sensing.gnss_rate_hz' acts only under sensing.preset != \"perfect\""),
    # sensing.attitude (sensors/attitude.py)
    ("sensing-unknown-attitude", ["simulate", *GNSS, 'sensing.attitude="maybe"'],
     "config key 'sensing.attitude' must be one of true, estimated; got 'maybe'"),
    ("sensing-attitude-under-perfect", ["simulate", "--set", 'sensing.attitude="estimated"'],
     "config key 'sensing.attitude' = \"estimated\" needs a sensing.preset other than \"perfect\""),
    ("sensing-negative-heading-noise", ["simulate", *GNSS, 'sensing.attitude="estimated"', "--set",
                                        "sensing.heading_noise_rad=-1"],
     "config key 'sensing.heading_noise_rad' must be non-negative (0 = the preset's value); got -1"),
]


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad_input")
    for name, text in FILES.items():
        (d / name).write_text(text)
    (d / "garbage.toml").write_bytes(bytes(range(256)) * 8)
    _airwake_tables(d)
    (d / "a_file").write_text("not a directory\n")
    from landing_jax.montecarlo.driver import _check_manifest
    from landing_jax.montecarlo.study import load_study

    _check_manifest(d / "held", load_study(d / "small.toml"), resume=False)  # a sweep's manifest, no run
    (d / "damaged").mkdir()
    (d / "damaged" / "summary.json").write_text("{not json")
    (d / "damaged" / "landings.csv").write_text("scenario,sample\n")
    return d


def _airwake_tables(d: Path) -> None:
    """Airwake tables (wind over deck): one without its y coordinate, one in m/s, one valid to 5 m/s ship speed."""
    import numpy as np

    from landing_jax.physics.wind_over_deck import save_table

    grid = dict(angle_deg=[0.0, 90.0], x_m=[0.0, 10.0], y_m=[-5.0, 5.0], z_m=[0.0, 5.0])
    field = np.zeros((2, 2, 2, 2, 3))
    save_table(d / "wake_speed.npz", **grid, mean=field, intensity=field, ship_speed_range_mps=(0.0, 5.0))
    ok = dict(np.load(d / "wake_speed.npz"))
    np.savez(d / "wake_nocoord.npz", **{k: v for k, v in ok.items() if k != "y_m"})
    np.savez(d / "wake_units.npz", **{**ok, "velocity_units": np.asarray("m/s")})


@pytest.fixture
def no_compile(monkeypatch):
    """Record JAX lowering and compile events (tracing alone is fine) and fail if a rollout would be built."""
    events: list[str] = []

    def listener(name, *args, **kwargs):
        if "backend_compile" in name or "to_mlir" in name:
            events.append(name)

    jax.monitoring.register_event_duration_secs_listener(listener)

    def refuse(*args, **kwargs):
        raise AssertionError("reached compilation")

    import landing_jax.montecarlo.engine as engine
    import landing_jax.simulate as simulate

    monkeypatch.setattr(engine, "executable", refuse)
    monkeypatch.setattr(simulate, "run_trajectory", refuse)
    yield events
    jax.monitoring.unregister_event_duration_listener(listener)


def test_corpus_is_large_enough():
    assert len(CASES) >= 25
    assert len({case[0] for case in CASES}) == len(CASES)


@pytest.mark.parametrize(("args", "message"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_one_line_exit_2_before_compiling(corpus, no_compile, args, message):
    argv = [a.replace("{d}", str(corpus)) for a in args]
    result = CliRunner().invoke(app, argv)
    output = result.output
    lines = [line for line in output.splitlines() if line.strip()]
    assert result.exit_code == 2, output
    assert len(lines) == 1, output
    assert lines[0].startswith("error: "), output
    assert message.replace("{d}", str(corpus)) in lines[0], output
    assert "Traceback" not in output
    assert not no_compile, f"compiled before refusing: {no_compile}"  # refused before any compile


def test_allow_unstable_warns_and_goes_on(corpus, no_compile):
    # With --allow-unstable the same gains give one warning line and the run goes on (here as far as the
    # dry run: printing the plan, nothing compiled).
    out = corpus / "unstable"
    result = CliRunner().invoke(app, ["sweep", str(corpus / "small.toml"), "--dry-run", "--out", str(out),
                                      "--set", "controller.rac.k8=5", "--allow-unstable"])
    assert result.exit_code == 0, result.output
    first = result.output.splitlines()[0]
    assert first.startswith("warning: scenario 'a': config key 'controller.rac.k8' breaks the stability condition "
                            "2 k8 > kc7 of Theorem 2") and "running anyway" in first
    assert not out.exists() and not no_compile


def test_stability_violations_lists_every_broken_condition():
    from landing_jax import config as cfg

    assert cfg.stability_violations(cfg.default_config()) == []
    c = cfg.load_config(None, ["controller.rpc.k2=1", "controller.rpc.kc4=10", "controller.rac.kc6=2",
                               "controller.rac.k8=10", 'simulation.mode="mission"'])
    found = cfg.stability_violations(c)
    assert [v.split("'")[1] for v in found] == ["controller.rpc.k2", "controller.rpc.kc4", "controller.rac.k8",
                                                 "controller.rac.kc6"]
    assert all("\n" not in v for v in found)
    # On the boundary (2 k6 = kc5) the strict inequality fails.
    edge = cfg.load_config(None, ["controller.rac.k6=1.5", "controller.rac.kc5=3"])
    assert len(cfg.stability_violations(edge)) == 1


def test_wind_condition_sets_steady_and_sigma():
    from landing_jax import config as cfg
    from landing_jax.montecarlo.study import load_study

    two = cfg.load_config(None, ["wind.condition=2"])
    assert (two["wind"]["steady"], two["wind"]["sigma"]) == (1.0, 15.0)
    one = cfg.load_config(None, ["wind.condition=1", "wind.sigma=8"])  # agreeing explicit values are fine
    assert (one["wind"]["steady"], one["wind"]["sigma"]) == (0.5, 8.0)
    assert cfg.load_config(None, ["wind.sigma=3"])["wind"]["sigma"] == 3.0  # condition 0: explicit values
    study = load_study(Path(__file__).resolve().parents[1] / "configs/paper/rpc_sea_state_2.toml",
                       ["wind.condition=0"])
    assert study.scenarios[0].config["wind"]["sigma"] == 2.0
    bad = cfg.default_config()
    bad["wind"]["condition"] = 2  # set without load_config: validate refuses the inconsistent values
    with pytest.raises(cfg.ConfigError, match="'wind.steady' must be 1 under wind.condition = 2"):
        cfg.validate(bad)


def test_no_compile_fixture_sees_a_compilation(no_compile):
    jax.jit(lambda x: x * 3.0 + 0.125)(1.0)  # a fresh function: one lowering and one compile
    assert no_compile


def test_ray_without_the_extra_installed(corpus, no_compile, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError, as without the [ray] extra
    result = CliRunner().invoke(app, ["sweep", f"{corpus}/small.toml", "--ray", "local", "--out", f"{corpus}/o_r2"])
    assert result.exit_code == 2, result.output
    assert result.output.strip() == "error: --ray needs the 'ray' package: pip install 'landing-jax[ray]'"
    assert not (corpus / "o_r2").exists() and not no_compile
