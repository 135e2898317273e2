"""The configuration reference covers every key, its ranges are the validator's, and no key set explicitly is a
silent no-op: each key is walked against the engine's inputs under several configurations."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest

from landing_jax import closed_loop
from landing_jax import config as cfg
from landing_jax import config_schema as schema
from landing_jax.config_reference import entries, reference_markdown, show_text

ROOT = Path(__file__).resolve().parents[1]

# Configurations under which the keys are walked: between them every read condition holds in one and fails in
# another (tests/test_config_reference.py::test_bases_cover_both_truth_values_of_every_condition).
BASES = {
    "default": [],
    "mission_quiescence_spectrum_pid": ['simulation.mode="mission"', 'mission.descent_trigger="quiescence"',
                                        'vessel.sea_model="spectrum"', 'initial.start="explicit"',
                                        'controller.approach="pid"', "options.zero_mean_rates=false"],
    "rpc_geometric_calm": ['simulation.mode="rpc"', 'controller.approach="geometric"', 'controller.descent="pid"',
                           "wind.sigma=0", "simulation.duration_s=20"],
    "mission_predicted_spectrum": ['simulation.mode="mission"', 'mission.descent_trigger="predicted"',
                                   'vessel.sea_model="spectrum"', 'initial.start="explicit"'],
    "mission_time_rpc_geometric": ['simulation.mode="mission"', 'controller.descent="geometric"',
                                   "simulation.duration_s=30"],
    # rotor overrides near the Iris's values, so that the walk's relative perturbations stay flyable
    "iris_x": ['vehicle.preset="iris"', 'vehicle.layout="x"', "vehicle.arm_length_m=0.25", "simulation.dt_s=0.0025",
               "simulation.duration_s=0.5", "vehicle.thrust_coefficient_N_s2_per_rad2=5.84e-6",
               "vehicle.speed_max_radps=1500", 'wind.model="airspeed"', "wind.speed_mps=6"],
    # wind over deck with a (synthetic) airwake table (iris_x flies it on the Iris, in m/s, without an airwake)
    "airspeed_table": ['wind.model="airspeed"', "wind.speed_kt=15", "wind.relative_direction_deg=30",
                       "vessel.forward_speed_mps=3", 'airwake.model="table"',
                       f'airwake.table="{ROOT / "tests" / "data" / "airwake_synthetic.npz"}"',
                       "landing_criteria.turbulence=true"],
    # touchdown contact (docs/model/contact.md): its gear written out, a securing force (which reads its delay), two
    # substeps (at 2.5 ms the automatic count is 1, which the walk's 0 -> 1 would not change)
    "contact": ['touchdown.model="contact"', "simulation.dt_s=0.0025", "touchdown.securing_force_N=10",
                "touchdown.substeps=2",
                "touchdown.feet_x_m=[0.2, 0.2, -0.2, -0.2]", "touchdown.feet_y_m=[0.2, -0.2, -0.2, 0.2]",
                "touchdown.feet_z_m=[-0.05, -0.05, -0.05, -0.05]"],
    # every sensor on (the marker too), the filter at the Iris's 400 Hz, the attitude estimated
    "iris_x_vision": ['vehicle.preset="iris"', 'vehicle.layout="x"', "vehicle.arm_length_m=0.25",
                      "simulation.dt_s=0.0025", "simulation.duration_s=0.5",
                      "vehicle.thrust_coefficient_N_s2_per_rad2=5.84e-6", "vehicle.speed_max_radps=1500",
                      'sensing.preset="vision"', 'controller.approach="pid"', 'controller.descent="pid"',
                      'sensing.attitude="estimated"'],
}

# Keys that the engine does not receive through ``closed_loop.build`` but something else reads.
NOT_ENGINE = {
    "simulation.seed": "the sample keys (rng: master seed and sample index)",
    "sweep.samples": "the sweep and envelope commands", "sweep.chunk_size": "the sweep and envelope commands",
}

# Keys whose parameter leaf is built whatever the condition, but which the loop does not use when the condition
# fails: the mechanism that leaves the value unused.
MASKED = {
    "mission.": "the phase logic runs only in simulation.mode = \"mission\" (Settings.mode), the trigger's "
                "own branch only (MissionParams.use_dwell, Settings.quiescence)",
    "controller.rpc.": "the approach law is not evaluated outside its phase (vector_field's law)",
    "controller.rac.": "the descent law is not evaluated outside its phase (vector_field's law)",
    "controller.pid.": "a controller's gains reach only its own law", "controller.geometric.": "as pid",
    "controller.estimates.": "only the RPC and RAC read the initial estimates",
    "options.disturbance_adaptation": "only the RPC and RAC adapt disturbance bounds",
    "initial.": "InitialConditions.hover selects the hover or the explicit start (jnp.where)",
    "wind.": "sigma = 0 multiplies the turbulence filters' input and output",
    "options.wave_amplitude": "Table 2's zeta is unused under the spectral sea",
    "options.centre_wave_displacement": "read only inside the zero_mean_rates branch (initial_state)",
    "options.turbulence_coupling": "wind.model = \"airspeed\" replaces the paper's disturbance (environment.flow)",
}


def _masked(key: str) -> bool:
    return any(key.startswith(prefix) for prefix in MASKED)


@pytest.fixture
def numpy_build():
    """``closed_loop.build`` with NumPy leaves (no device transfers: ~0.2 ms a build instead of 25 ms)."""

    def inputs(config):
        import jax

        params, settings = closed_loop.build(config, host=True)
        return [np.asarray(x) for x in jax.tree_util.tree_leaves(params)], settings

    return inputs


def _same(a, b) -> bool:
    (la, sa), (lb, sb) = a, b
    return sa == sb and len(la) == len(lb) and all(
        x.shape == y.shape and np.array_equal(x, y, equal_nan=True) for x, y in zip(la, lb))


def _perturbed(config: cfg.Config, key: str) -> cfg.Config | None:
    """``config`` with ``key`` changed to another valid value (None when no candidate validates)."""
    value = cfg.get(config, key)
    if isinstance(value, bool):
        candidates = [not value]
    elif key in cfg.CHOICES:
        candidates = [c for c in cfg.CHOICES[key] if c != value]
    elif key == "wind.condition":
        candidates = [c for c in (2, 1, 0) if c != value]
    elif key in ("controller.approach", "controller.descent"):
        candidates = [c for c in ("pid", "geometric", "rpc", "rac") if c != value]
    elif isinstance(value, str):
        candidates = []  # vessel.rao_file: the only table shipped is the default's own (test_rao.py loads others)
    elif isinstance(value, int):
        candidates = [value + 1, value - 1]
    elif key.startswith("sensing.") and value == 0.0:  # 0 = the preset's value; 0.01 is a preset's own value
        candidates = [0.013, 0.5, 2.0]
    elif isinstance(value, float):
        candidates = [c for c in (value * 1.1 + 0.01, value * 0.9 - 0.01, value * 0.5, value + 1.0) if c != value]
    else:  # a list: its first entry
        first = value[0]
        candidates = [[first * 1.1 + 0.01, *value[1:]], [first * 0.9, *value[1:]]]
    for candidate in candidates:
        out = copy.deepcopy(config)
        node = out
        *head, leaf = key.split(".")
        for part in head:
            node = node[part]
        node[leaf] = candidate
        try:
            if key == "wind.condition":  # a shortcut for wind.steady and wind.sigma
                cfg.apply_wind_condition(out)
            cfg.validate(out)
        except cfg.ConfigError:
            continue
        return out
    return None


@pytest.fixture(scope="module")
def bases():
    return {name: cfg.load_config(None, overrides) for name, overrides in BASES.items()}


def test_reference_covers_every_key_with_type_unit_range_and_meaning():
    rows = entries()
    assert [e["key"] for e in rows] == list(cfg.DEFAULT_KEYS)
    for e in rows:
        assert e["type"] and e["unit"] and e["range"] and e["read_when"], e
        assert e["meaning"].strip(), f"{e['key']} has no meaning (a comment in defaults/default.toml)"
    text = reference_markdown()
    for e in rows:
        assert f"| `{e['key'].rsplit('.', 1)[1]}` |" in text


def test_committed_reference_page_is_up_to_date():
    page = ROOT / "docs" / "reference" / "config.md"
    assert page.read_text() == reference_markdown(), "regenerate: landing-jax config reference --out " \
                                                     "docs/reference/config.md"


def _read_base(key: str, bases: dict[str, cfg.Config]) -> cfg.Config:
    return next(b for b in bases.values() if schema.is_read(key, cfg._flatten(b)))


def test_every_stated_range_is_the_validators(bases):
    """Each finite bound of a numeric range: a value beyond it is refused naming the key; the default is inside."""
    table = schema.ranges(cfg.CHOICES)
    probed = 0
    for key in cfg.DEFAULT_KEYS:
        spec = schema.range_of(key, table)
        if not isinstance(spec, tuple):
            continue
        lo, lo_in, hi, hi_in = spec
        default = cfg.get(cfg.default_config(), key)
        assert (lo is None or (default >= lo if lo_in else default > lo)) and \
               (hi is None or (default <= hi if hi_in else default < hi)), (key, default, spec)
        base = _read_base(key, bases)
        integer = isinstance(default, int)
        for bound, inclusive, direction in ((lo, lo_in, -1), (hi, hi_in, +1)):
            if bound is None:
                continue
            step = 1 if integer else max(1e-9, abs(bound) * 1e-9)
            outside = bound + direction * step if inclusive else bound
            if integer:
                outside = int(outside)
            config = copy.deepcopy(base)
            node = config
            *head, leaf = key.split(".")
            for part in head:
                node = node[part]
            node[leaf] = outside
            with pytest.raises(cfg.ConfigError, match=key.replace(".", r"\.").replace("*", "")):
                cfg.validate(config)
            probed += 1
    assert probed >= 60


def test_bases_cover_both_truth_values_of_every_condition(bases):
    flats = [cfg._flatten(b) for b in bases.values()]
    for key in cfg.DEFAULT_KEYS:
        if schema.condition_of(key) is None:
            continue
        truth = {schema.is_read(key, f) for f in flats}
        assert truth == {True, False}, f"{key}: the bases only give is_read = {truth}"


def test_no_key_is_a_silent_no_op(bases, numpy_build):
    """Walk every key under every base: a key the schema says is read changes the engine's inputs (or is read
    by a named non-engine reader); a key it says is not read is refused with one line naming the model, and
    leaves the engine's inputs unchanged unless a named mechanism leaves its value unused."""
    checked_read = checked_unread = 0
    for name, base in bases.items():
        flat = cfg._flatten(base)
        reference = numpy_build(base)
        for key in cfg.DEFAULT_KEYS:
            changed = _perturbed(base, key)
            if changed is None:
                # vehicle.preset: "iris" needs a plant step dividing 1/400 s (flipped under the iris_x base);
                # airwake.model / airwake.table: another model needs wind.model = "airspeed", another table a file;
                # wind.model: "paper" refuses an airwake (flipped under the iris_x base);
                # sensing.preset: a sensor preset needs the discrete controller (flipped under iris_x_vision)
                # sensing.attitude: "estimated" needs a sensor preset (flipped under iris_x_vision)
                # landing_criteria.turbulence: true needs wind.model = "airspeed" (flipped under the airspeed bases)
                # control.rate_hz: the walk's candidates (0.01, 0, 1 Hz) are below the sensors' rates under
                # iris_x_vision (refused; walked under iris_x)
                assert key in ("vessel.rao_file", "vehicle.preset", "airwake.model", "airwake.table",
                               "wind.model", "sensing.preset", "sensing.attitude", "landing_criteria.turbulence") or (
                    name == "iris_x_vision" and key == "control.rate_hz") or key.startswith(
                    ("controller.approach", "controller.descent")), \
                    f"{key}: no valid perturbation under {name}"
                continue
            if schema.is_read(key, flat):
                if key in NOT_ENGINE or schema.read_by_verdict(key):
                    continue
                assert not _same(numpy_build(changed), reference), \
                    f"{key} is declared read under {name} but changes nothing the engine receives"
                checked_read += 1
            else:
                reason = schema.unread_reason(key, flat)
                # a gain of a controller that neither phase selects says so; any other key names its condition
                wording = ("which is not selected" if schema.unselected_controller(key, flat) else "acts only under")
                assert reason and wording in reason and "\n" not in reason
                with pytest.raises(cfg.ConfigError, match=wording):
                    cfg.check_reads_of(changed, [key])
                if not _masked(key):
                    assert _same(numpy_build(changed), reference), \
                        f"{key} is declared unread under {name} but changes the engine's inputs"
                checked_unread += 1
    assert checked_read > 300 and checked_unread > 100


@pytest.mark.parametrize("overrides, message", [
    (["vessel.wave_heading_deg=90"], 'acts only under vessel.sea_model = "spectrum"'),
    (["mission.dwell_time_s=2"], 'acts only under simulation.mode = "mission"'),
    (["controller.rac.k5=6", 'simulation.mode="rpc"'], 'controller.descent = "rac"'),
    (["wind.sigma=0", "wind.airspeed_mps=3"], "acts only under wind.sigma > 0"),
    (["initial.quad_position_m=[1, 1, 1]"], 'initial.start = "explicit"'),
    # a baseline's gain while neither phase selects it; the paper's tables keep their read condition
    (["controller.pid.kp_rate=20"], "config key 'controller.pid.kp_rate' sets a gain of controller 'pid', which is "
                                    "not selected (controller.approach = 'rpc', controller.descent = 'rac')"),
    (["controller.approach=pid", "controller.rpc.k1=2"], 'acts only under controller.approach = "rpc"'),
    # selected, but for a phase that does not fly: its read condition
    (["controller.descent=pid", 'simulation.mode="rpc"', "controller.pid.kp_rate=20"],
     'acts only under controller.approach = "pid" and simulation.mode != "rac", or controller.descent = "pid"'),
])
def test_unread_overrides_are_refused_with_the_model_that_reads_them(overrides, message):
    with pytest.raises(cfg.ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        cfg.load_config(None, overrides)


def test_a_file_value_equal_to_the_default_is_not_refused(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[vessel]\nwave_heading_deg = 30.0\n")  # the default: sets nothing
    cfg.load_config(path)
    path.write_text("[vessel]\nwave_heading_deg = 90.0\n")
    with pytest.raises(cfg.ConfigError, match="wave_heading_deg"):
        cfg.load_config(path)


def test_study_base_key_needs_one_reading_scenario(tmp_path):
    from landing_jax.montecarlo.study import load_study

    path = tmp_path / "s.toml"
    path.write_text('[mission]\ndwell_time_s = 2.0\n\n[[scenarios]]\nname = "a"\noverrides = {}\n\n[[scenarios]]\n'
                    'name = "b"\noverrides = { "simulation.mode" = "mission", "mission.descent_trigger" = "dwell" }\n')
    load_study(path)  # scenario b reads it
    path.write_text('[mission]\ndwell_time_s = 2.0\n\n[[scenarios]]\nname = "a"\noverrides = {}\n')
    with pytest.raises(cfg.ConfigError, match="dwell_time_s"):
        load_study(path)
    path.write_text('[[scenarios]]\nname = "a"\noverrides = { "vessel.wave_heading_deg" = 90.0 }\n')
    with pytest.raises(cfg.ConfigError, match="scenario 'a'.*wave_heading_deg"):
        load_study(path)
    # a base gain of a controller: read when one scenario selects the controller, refused when none does
    path.write_text('[controller.pid]\nkp_rate = 20.0\n\n[[scenarios]]\nname = "a"\noverrides = {}\n\n[[scenarios]]\n'
                    'name = "b"\noverrides = { "controller.descent" = "pid" }\n')
    load_study(path)
    path.write_text('[controller.pid]\nkp_rate = 20.0\n\n[[scenarios]]\nname = "a"\noverrides = {}\n')
    with pytest.raises(cfg.ConfigError, match="'controller.pid.kp_rate' sets a gain of controller 'pid', which is not"):
        load_study(path)


def test_every_shipped_config_and_study_loads():
    from landing_jax.montecarlo.study import load_study

    for path in sorted((ROOT / "configs").glob("*/*.toml")):
        load_study(path)


def test_config_show_marks_set_and_unread_keys():
    text = show_text(cfg.load_config(None, ["vessel.sea_state=5"]))
    line = next(x for x in text.splitlines() if x.startswith("sea_state ="))
    assert "(set)" in line and line.startswith("sea_state = 5")
    heading = next(x for x in text.splitlines() if x.startswith("wave_heading_deg ="))
    assert "not read here" in heading and "[deg]" in heading
    import tomllib

    parsed = tomllib.loads(text)  # the shown text is TOML: it round-trips to the configuration
    assert parsed["vessel"]["sea_state"] == 5 and math.isclose(parsed["simulation"]["dt_s"], 0.02)


def test_a_scenarios_full_config_written_with_read_keys_only_loads_and_flies_the_same(tmp_path, numpy_build):
    """tune writes one scenario's whole configuration; read_keys_only resets what that scenario does not read
    (the other scenarios' base keys), so the file loads again and gives the engine the same inputs."""
    from landing_jax.montecarlo.study import load_study

    for scenario in load_study(None).scenarios:  # the Fig. 8 study: hover and mission scenarios
        path = tmp_path / f"{scenario.name}.toml"
        path.write_text(cfg.to_toml(cfg.read_keys_only(scenario.config)))
        loaded = cfg.load_config(path)
        assert _same(numpy_build(loaded), numpy_build(scenario.config)), scenario.name
