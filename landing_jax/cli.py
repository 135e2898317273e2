"""``landing-jax``: command-line entry point. Thin: parsing and error reporting only."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from typer.core import TyperGroup

from landing_jax.config import ConfigError, load_config, stability_violations

# The click exception classes typer raises (its own copy in recent typer, click's in older ones).
_CLICK_EXCEPTION = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")


class _OneLineErrors(TyperGroup):
    """Report a command-line usage error (bad option value, unknown option, missing argument) as one
    ``error: ...`` line with exit status 2, like a configuration error, instead of a usage box."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            result = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except _CLICK_EXCEPTION as err:
            if type(err).__name__ == "NoArgsIsHelpError":  # no arguments at all: show the help
                return super().main(args, prog_name, complete_var, standalone_mode=True, **extra)
            message = " ".join(err.format_message().split())
            typer.echo(f"error: {message}", err=True)
            sys.exit(err.exit_code)
        except typer.Abort:
            typer.echo("error: aborted", err=True)
            sys.exit(1)
        sys.exit(result if isinstance(result, int) else 0)


def _hide_flag_types() -> None:
    """Boolean flags show no ``<bool>`` type in the help (``--no-plots``, ``--help``): they take no value."""
    from typer.core import TyperOption

    shown = getattr(TyperOption, "display_type_rich", None)
    if shown is None or getattr(shown, "_flags_hidden", False):  # another typer: its own help is kept
        return

    def display_type_rich(self, ctx):
        return None if getattr(self, "is_flag", False) else shown(self, ctx)

    display_type_rich._flags_hidden = True
    TyperOption.display_type_rich = display_type_rich


_hide_flag_types()

app = typer.Typer(add_completion=False, no_args_is_help=True, cls=_OneLineErrors,
                  help="Monte-Carlo engine for quadrotor landing on a vessel (saturated adaptive SMC).")

ConfigArg = Annotated[Path | None, typer.Argument(help="TOML config; omitted = the built-in default.")]
SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", metavar="KEY=VALUE",
    help="Set a config key, e.g. --set vessel.sea_state=5; repeat it for more keys. VALUE is TOML: 0.5, true, "
         "\"spectrum\", [0, 0, 0.5] (a bare word is a string). `landing-jax config show` prints every key.")]
SeedOpt = Annotated[int | None, typer.Option("--seed", help="Master seed (default: simulation.seed).")]
X64Opt = Annotated[bool, typer.Option("--x64", help="Run in float64 (same as simulation.dtype=float64).")]
UnstableOpt = Annotated[bool, typer.Option(
    "--allow-unstable", help="Run gains that break the stability conditions of Theorems 1-2 (with a warning).")]
RayOpt = Annotated[str | None, typer.Option(
    "--ray", help="Run the chunks as Ray tasks on the cluster at this address ('local': start one here); "
                  "the results are written here (the \\[ray] extra).")]

FormatOpt = Annotated[str, typer.Option("--format", help="Figure file format: png, svg or pdf (vector, for a paper).")]
DpiOpt = Annotated[float, typer.Option("--dpi", help="Resolution of png figures (and of images in svg/pdf), dots "
                                                     "per inch.")]


def _figure_format(fmt: str, dpi: float) -> tuple[str, float]:
    """``(--format, --dpi)``, checked before anything runs (one-line error)."""
    from landing_jax.plotting.output import check_format

    try:
        check_format(fmt, dpi)
    except ValueError as err:
        fail(str(err))
    return fmt, dpi


def _ray_address(ray: str | None) -> str | None:
    """``--ray``'s cluster address for ``run_sweep`` (None: start a local cluster, or no Ray at all)."""
    return None if ray in (None, "", "local") else ray


@app.callback()
def _root(
    ctx: typer.Context,
    cache_dir: Annotated[Path | None, typer.Option(
        "--cache-dir", help="JAX's persistent compilation cache here (default: the per-user cache directory, "
                            "or $LANDING_JAX_CACHE_DIR; 'off' disables).")] = None,
    no_cache: Annotated[bool, typer.Option("--no-cache", help="Compile everything afresh, cache nothing.")] = False,
) -> None:
    """Monte-Carlo engine for quadrotor landing on a vessel (saturated adaptive SMC)."""
    from landing_jax import cache

    global _CACHE_DIR
    _CACHE_DIR = cache.resolve(cache_dir, disabled=no_cache)
    if ctx.invoked_subcommand == "cache":  # only looks at the directory
        return
    try:
        cache.enable(_CACHE_DIR)
    except OSError as err:
        fail(f"cannot use the compilation cache directory '{_CACHE_DIR}': {err.strerror or err} "
             "(--cache-dir DIR or --no-cache)")


_CACHE_DIR: Path | None = None


def fail(message: str, code: int = 2) -> None:
    """Print a one-line error and exit with ``code``."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def _check_set_syntax(set_: list[str] | None, config: Path | None = None) -> None:
    """``--set KEY VALUE`` (a space for the ``=``): one line that shows the form meant, before the VALUE is
    taken for the CONFIG argument."""
    for text in set_ or []:
        if "=" not in text:
            value = f"={config}" if config is not None and not config.exists() else "=VALUE"
            fail(f"--set '{text}' must look like KEY=VALUE (did you mean --set {text}{value}?)")


def out_dir(path: Path, option: str = "--out") -> Path:
    """``path`` as an output directory: refused (one line, exit 2) when it is a file."""
    if path.exists() and not path.is_dir():
        fail(f"{option} '{path}' is a file, not a directory")
    return path


def in_dir(path: Path, what: str) -> Path:
    """``path`` as an input directory: refused when missing or a file."""
    if not path.exists():
        fail(f"{what} '{path}' does not exist")
    if not path.is_dir():
        fail(f"{what} '{path}' is a file, not a directory")
    return path


def out_file(path: Path, option: str = "--out") -> Path:
    """``path`` as an output file: refused when it is a directory."""
    if path.is_dir():
        fail(f"{option} '{path}' is a directory, not a file")
    return path


def status_line(message: str) -> None:
    """A status line on a terminal (stderr) before long work that prints nothing, e.g. a compile."""
    if sys.stderr.isatty():
        typer.echo(message, err=True)


def _extra(set_: list[str] | None, seed: int | None, x64: bool) -> list[str]:
    extra = list(set_ or [])
    if seed is not None:
        extra.append(f"simulation.seed={seed}")
    if x64:
        extra.append('simulation.dtype="float64"')
    return extra


def _overrides(set_: list[str] | None, seed: int | None, x64: bool, config: Path | None, command: str) -> list[str]:
    """The ``--set`` / ``--seed`` / ``--x64`` overrides of ``command``, after the syntax and command-key checks."""
    from landing_jax.config import check_command_keys

    _check_set_syntax(set_, config)
    try:
        check_command_keys(command, [t.split("=", 1)[0].strip() for t in set_ or []])
    except ConfigError as err:
        fail(str(err))
    return _extra(set_, seed, x64)


def _config(config: Path | None, overrides: list[str] | None, seed: int | None, x64: bool, command: str):
    extra = _overrides(overrides, seed, x64, config, command)
    try:
        return load_config(config, extra)
    except ConfigError as err:
        fail(str(err))


def _check_stability(configs: dict[str, dict], allow_unstable: bool, record: bool = False,
                     batch: int | None = None) -> None:
    """Refuse (exit 2) what the model cannot compute, before anything is compiled.

    ``configs`` maps a scenario name (``""`` for a single run) to its configuration; one line either way.
    A step count or memory beyond the machine (``validity.hard_limits``) is always an error; gains that
    break a condition of Theorems 1-2 and a step outside RK4's stability region for the loop's fastest
    mode (``validity.stability_problems``) are errors that ``--allow-unstable`` turns into a warning.
    """
    from landing_jax import validity

    for name, c in configs.items():
        hard = validity.hard_limits(c, record=record, batch=batch)
        if hard:
            fail(f"{f'scenario {name!r}: ' if name else ''}{hard[0]}")
    found = [(name, v) for name, c in configs.items() for v in stability_violations(c) + validity.stability_problems(c)]
    if not found:
        return
    name, first = found[0]
    where = f"scenario '{name}': " if name else ""
    more = f" (and {len(found) - 1} more)" if len(found) > 1 else ""
    if allow_unstable:
        typer.echo(f"warning: {where}{first}{more}; running anyway (--allow-unstable)", err=True)
    else:
        fail(f"{where}{first}{more}; pass --allow-unstable to run it anyway")


def _check_study(study, allow_unstable: bool) -> None:
    """``_check_stability`` of every scenario of a sweep's or envelope's study, with its compiled batch."""
    from landing_jax.montecarlo.engine import padded_size

    _check_stability({s.name: s.config for s in study.scenarios}, allow_unstable,
                     batch=padded_size(min(study.chunk_size, study.samples)))


@app.command()
def simulate(
    config: ConfigArg = None,
    out: Annotated[Path, typer.Option("--out", help="Output directory.")] = Path("results/simulate"),
    seed: SeedOpt = None,
    set_: SetOpt = None,
    x64: X64Opt = False,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the figures.")] = False,
    allow_unstable: UnstableOpt = False,
    figure_format: FormatOpt = "png",
    dpi: DpiOpt = 120,
) -> None:
    """Run one trajectory; write trajectory.npz, summary.json and figures to --out (a new or empty directory)."""
    figures = _figure_format(figure_format, dpi)
    cfg = _config(config, set_, seed, x64, command="simulate")
    _check_stability({"": cfg}, allow_unstable, record=True)
    out_dir(out)
    if out.is_dir() and any(out.iterdir()):
        held = sorted(p.name for p in out.iterdir())
        shown = ", ".join(held[:3]) + (", ..." if len(held) > 3 else "")
        fail(f"--out '{out}' already holds {len(held)} file(s) ({shown}); "
             "choose a new directory or remove it")
    from landing_jax.simulate import simulate as run

    status_line("compiling the recorded rollout (10-30 s the first time on 2 cores; cached afterwards) ...")
    try:
        summary = run(cfg, out, plots=not no_plots, figure_format=figures[0], figure_dpi=figures[1])
    except OSError as err:
        fail(f"cannot write to '{out}': {err.strerror or err}")
    shown = {k: summary[k] for k in ("status", "safe", "fail_reason", "final_relative_position", "touchdown")
             if k in summary}
    typer.echo(json.dumps(shown))
    typer.echo("verdict: safe landing" if summary["safe"] else
               f"verdict: not safe ({summary['fail_reason']}; the limits are [landing_criteria])")
    typer.echo(f"wrote {out}/trajectory.npz, {out}/summary.json and {len(summary.get('figures', []))} figures")


@app.command()
def sweep(
    config: Annotated[Path | None, typer.Argument(
        help="Study or config TOML; omitted = the built-in paper study (configs/paper/fig8.toml).")] = None,
    samples: Annotated[int | None, typer.Option("--samples", help="Samples per scenario.")] = None,
    chunk_size: Annotated[int | None, typer.Option("--chunk-size", help="Samples per compiled batch.")] = None,
    out: Annotated[Path, typer.Option("--out", help="Output directory.")] = Path("results"),
    seed: SeedOpt = None,
    set_: SetOpt = None,
    x64: X64Opt = False,
    resume: Annotated[bool, typer.Option("--resume", help="Continue an interrupted sweep in --out.")] = False,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the figures.")] = False,
    csv: Annotated[bool, typer.Option(
        "--csv", help="Also write landings.csv for a sweep above 100000 rows (always written below).")] = False,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No progress bar.")] = False,
    allow_unstable: UnstableOpt = False,
    dry_run: Annotated[bool, typer.Option(
        "--dry-run", help="Print the plan and estimates; run, write and compile nothing.")] = False,
    ray: RayOpt = None,
    distributed: Annotated[bool, typer.Option(
        "--distributed", help="Multi-host: jax.distributed.initialize() from the environment; each process "
                              "runs its share of the chunks into a shared --out.")] = False,
    figure_format: FormatOpt = "png",
    dpi: DpiOpt = 120,
) -> None:
    """Monte-Carlo sweep: N samples per scenario; writes the landings/ Parquet dataset (and landings.csv up to
    100000 rows), summary.json and plots to --out."""
    from landing_jax.montecarlo.driver import SweepError, SweepIncomplete, run_sweep

    figures = _figure_format(figure_format, dpi)
    if distributed and ray is not None:
        fail("--ray and --distributed are two ways to scale out; choose one")
    if distributed:
        import os

        import jax

        # The coordinator comes from JAX_COORDINATOR_ADDRESS (read by JAX); the process count and id from
        # JAX_NUM_PROCESSES / JAX_PROCESS_ID when set, else from JAX's cluster detection (SLURM, Open MPI, ...).
        kwargs = {key: int(os.environ[env]) for env, key in (("JAX_NUM_PROCESSES", "num_processes"),
                                                             ("JAX_PROCESS_ID", "process_id"))
                  if os.environ.get(env, "").isdigit()}
        try:
            jax.distributed.initialize(**kwargs)
        except (RuntimeError, ValueError) as err:
            fail(f"--distributed: cannot initialise jax.distributed: {str(err).splitlines()[0]}")
    from landing_jax.montecarlo.study import load_study

    extra = _overrides(set_, seed, x64, config, "sweep")
    for name, value in (("--samples", samples), ("--chunk-size", chunk_size)):
        if value is not None and value < 1:
            fail(f"{name} must be at least 1; got {value}")
    out_dir(out)
    try:
        study = load_study(config, extra, samples=samples, chunk_size=chunk_size)
    except ConfigError as err:
        fail(str(err))
    _check_study(study, allow_unstable)
    if dry_run:
        from landing_jax.montecarlo.driver import dry_run as make_plan

        try:
            _print_plan(make_plan(study, out, resume=resume))
        except SweepError as err:
            fail(str(err))
        return
    try:
        summary = run_sweep(study, out, resume=resume, progress=not no_progress, plots=not no_plots,
                            csv=True if csv else None, ray=ray is not None,
                            ray_address=_ray_address(ray), figure_format=figures[0], figure_dpi=figures[1])
    except SweepIncomplete as err:
        typer.echo(str(err))
        return
    except SweepError as err:
        fail(str(err))
    except KeyboardInterrupt:
        _interrupted(out, study)
    except OSError as err:
        fail(f"cannot write to '{out}': {err.strerror or err}")
    for name, s in summary["scenarios"].items():
        within = s["within"]
        typer.echo(f"{name:22s} landed {s['landed']:5d}/{s['samples']:<5d} diverged {s['diverged']:3d} "
                   f"r50 {_fmt(s['r50'])} m  r95 {_fmt(s['r95'])} m  "
                   f"in 0.2 m {_fmt(within['0.2']['fraction'])}  in 0.45 m {_fmt(within['0.45']['fraction'])}")
        typer.echo(f"{'':22s} {verdict_text(s)}")
    t = summary["timing"]
    n_figures = len(summary.get("figures", []))
    tables = f"{out}/landings/" + (", landings.csv" if summary["landings"]["csv"] else "")
    typer.echo(f"wrote {tables}, {out}/summary.json and {n_figures} figures "
               f"(compile {t['compile_s']:.1f} s for {t['executables']} executable(s), "
               f"run {t['run_s']:.1f} s, wall {t['wall_s']:.1f} s)")


CELLS_SHOWN = 40  # envelope cells printed with their verdict (all of them are in envelope.csv)


@app.command()
def envelope(
    config: ConfigArg = None,
    axis: Annotated[list[str] | None, typer.Option(
        "--axis", help="KEY=VALUES: 0..8 (integers), 0,0.5,1 (list) or 0:180:30 (start:stop:step, inclusive).")] = None,
    samples: Annotated[int | None, typer.Option("--samples", help="Samples per cell.")] = None,
    chunk_size: Annotated[int | None, typer.Option("--chunk-size", help="Samples per compiled batch.")] = None,
    out: Annotated[Path, typer.Option("--out", help="Output directory.")] = Path("results/envelope"),
    seed: SeedOpt = None,
    set_: SetOpt = None,
    x64: X64Opt = False,
    resume: Annotated[bool, typer.Option("--resume", help="Continue an interrupted envelope in --out.")] = False,
    dry_run: Annotated[bool, typer.Option(
        "--dry-run", help="Print the grid, the plan and estimates; run, write and compile nothing.")] = False,
    level: Annotated[float, typer.Option(
        "--level", help="Contour where the Wilson 95 % lower bound of p_safe reaches this.")] = 0.95,
    max_samples: Annotated[int, typer.Option(
        "--max-samples", help="Refuse grids of more cells x samples than this.")] = 2_000_000,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the figures.")] = False,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No progress bar.")] = False,
    allow_unstable: UnstableOpt = False,
    ray: RayOpt = None,
    figure_format: FormatOpt = "png",
    dpi: DpiOpt = 120,
) -> None:
    """Safe-landing envelope: p_safe over a grid of array-parameter keys (envelope.csv, envelope.json, maps)."""
    from landing_jax.montecarlo import envelope as env
    from landing_jax.montecarlo.driver import SweepError

    figures = _figure_format(figure_format, dpi)
    for name, value in (("--samples", samples), ("--chunk-size", chunk_size), ("--max-samples", max_samples)):
        if value is not None and value < 1:
            fail(f"{name} must be at least 1; got {value}")
    if not 0.0 < level < 1.0:
        fail(f"--level must be between 0 and 1; got {level}")
    for text in axis or []:
        if "=" not in text:
            values = f"={config}" if config is not None and not config.exists() else "=VALUES"
            fail(f"--axis '{text}' must look like KEY=VALUES (did you mean --axis {text}{values}?)")
    out_dir(out)
    try:
        axes = [env.parse_axis(a) for a in axis or []]
        extra = _overrides(set_, seed, x64, config, "envelope")
        study = env.build_study(config, extra, axes, samples, chunk_size, max_samples)
    except ConfigError as err:
        fail(str(err))
    _check_study(study, allow_unstable)
    n_cells = len(study.scenarios)
    unreachable = reachable_level(study.samples) < level
    if unreachable:
        typer.echo(f"warning: {study.samples} samples per cell give a Wilson 95 % lower bound of at most "
                   f"{reachable_level(study.samples):.3f} (all safe), below --level {level:g}: no cell can enter the "
                   f"envelope; --level {level:g} needs at least {samples_for_level(level)} samples per cell", err=True)
    if dry_run:
        try:
            p = env.describe_plan(study, axes, out, resume)
        except SweepError as err:
            fail(str(err))
        for a in p["axes"]:
            typer.echo(f"axis {a['key']}: {len(a['values'])} values {', '.join(f'{v:g}' for v in a['values'])}")
        sw = p["sweep"]
        typer.echo(f"grid: {n_cells} cells x {study.samples} samples = {sw['samples']} samples, seed {sw['seed']}; "
                   f"{sw['chunks']} chunks of {sw['chunk_size']} ({sw['chunks_saved']} saved); "
                   f"{sw['executables']} executable(s) to compile")
        e = sw["estimate"]
        typer.echo(f"estimate (fixed costs, not a measurement): compile ~{e['compile_s']:.0f} s, "
                   f"run <= {e['run_s_max']:.0f} s, peak memory ~{e['peak_memory_mb']:.0f} MB")
        typer.echo(f"dry run: nothing run or written ({out})")
        return
    try:
        result = env.run_envelope(study, axes, out, level=level, resume=resume, progress=not no_progress,
                                  plots=not no_plots, ray=ray is not None,
                                  ray_address=_ray_address(ray), figure_format=figures[0], figure_dpi=figures[1])
    except SweepError as err:
        fail(str(err))
    except KeyboardInterrupt:
        _interrupted(out, study)
    except OSError as err:
        fail(f"cannot write to '{out}': {err.strerror or err}")
    safe = sum(r["safe"] for r in result["rows"])
    n = sum(r["samples"] for r in result["rows"])
    inside = sum(1 for r in result["rows"] if r["p_safe_lo"] >= level)
    t = result["timing"]
    rows = result["rows"]
    for row in rows[:CELLS_SHOWN]:
        cell = ", ".join(f"{a.key} = {row[a.key]:g}" for a in axes)
        typer.echo(f"{cell}: {verdict_text(row)}")
    if len(rows) > CELLS_SHOWN:
        typer.echo(f"... and {len(rows) - CELLS_SHOWN} more cells in {out}/envelope.csv")
    typer.echo(f"{n_cells} cells x {study.samples} samples: {safe}/{n} safe; {inside} cell(s) with the Wilson lower "
               f"bound >= {level:g}" + (f" (unreachable with {study.samples} samples per cell: "
                                       f"{samples_for_level(level)} needed)" if unreachable else ""))
    typer.echo(f"wrote {out}/envelope.csv, {out}/envelope.json and {len(result.get('figures', []))} figures "
               f"(compile {t['compile_s']:.1f} s for {t['executables']} executable(s), run {t['run_s']:.1f} s, "
               f"wall {t['wall_s']:.1f} s, peak RSS {result['peak_rss_mb']:.0f} MB)")


@app.command("envelope-compare")
def envelope_compare(
    base: Annotated[Path, typer.Argument(help="Output directory of the reference envelope (e.g. the dwell trigger).")],
    other: Annotated[Path, typer.Argument(help="Output directory of the envelope to compare with it.")],
    out: Annotated[Path | None, typer.Option(
        "--out", help="Output directory (default: OTHER/compare_<BASE's name>).")] = None,
    level: Annotated[float | None, typer.Option(
        "--level", help="Envelope level for 'inside' (default: BASE's --level).")] = None,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the figures.")] = False,
    figure_format: FormatOpt = "png",
    dpi: DpiOpt = 120,
) -> None:
    """Paired difference of two envelopes' p_safe per cell (same grid, seed and samples: common random
    numbers), with Newcombe's paired 95 % interval: comparison.csv, .json, .md and difference heat maps."""
    from landing_jax.montecarlo import envelope as env

    figures = _figure_format(figure_format, dpi)
    if level is not None and not 0.0 < level < 1.0:
        fail(f"--level must be between 0 and 1; got {level}")
    in_dir(base, "envelope directory")
    in_dir(other, "envelope directory")
    if out is not None:
        out_dir(out)
    try:
        result = env.compare_envelopes(base, other, level)
    except ConfigError as err:
        fail(str(err))
    out = out or other / f"compare_{base.resolve().name}"
    try:
        paths = env.write_comparison(result, out, base.resolve().name, other.resolve().name, plots=not no_plots,
                                     figure_format=figures[0], figure_dpi=figures[1])
    except OSError as err:
        fail(f"cannot write to '{out}': {err.strerror or err}")
    typer.echo(f"{result['cells']} cells: inside the envelope {result['cells_inside_base']} ({base}) -> "
               f"{result['cells_inside_other']} ({other}), {result['cells_gained']} gained, {result['cells_lost']} "
               f"lost; paired 95 % interval above 0 in {result['cells_better']} cells, below 0 in "
               f"{result['cells_worse']}")
    typer.echo(f"wrote {len(paths)} files to {out}")


def _interrupted(out: Path, study) -> None:
    """After a stopped sweep or envelope: how many chunks are saved, and exit 130."""
    from landing_jax.montecarlo.driver import _chunks_present, plan

    chunks = plan(study)
    typer.echo(f"interrupted: {len(_chunks_present(out, chunks))} of {len(chunks)} chunks saved in {out}; "
               "rerun with --resume", err=True)
    raise typer.Exit(130) from None


def leading_fail_reason(reasons: dict[str, int]) -> tuple[str, int] | None:
    """The most frequent reason a sample was not safe (``none`` aside), or None when every sample was safe."""
    failed = {r: n for r, n in reasons.items() if r != "none" and n > 0}
    return max(failed.items(), key=lambda item: item[1]) if failed else None


def verdict_text(s: dict) -> str:
    """``P(safe) 0.312 [0.181, 0.480] (10/32 safe); leading fail reason: deck_inclination (22)`` of a
    scenario's summary (or an envelope row: ``safe``, ``samples``, ``p_safe``, ``p_safe_lo/hi``, ``n_<reason>``)."""
    if "p_safe" in s and isinstance(s["p_safe"], dict):
        p, (lo, hi) = s["p_safe"]["fraction"], s["p_safe"]["ci95"]
        reasons = s.get("fail_reasons", {})
    else:
        p, lo, hi = s["p_safe"], s["p_safe_lo"], s["p_safe_hi"]
        reasons = {k[2:]: int(v) for k, v in s.items() if k.startswith("n_")}
    lead = leading_fail_reason(reasons)
    tail = f"leading fail reason: {lead[0]} ({lead[1]})" if lead else "no sample failed"
    counts = f"{int(s['safe'])}/{int(s['samples'])} safe"
    return f"P(safe) {_fmt(p)} [{_fmt(lo)}, {_fmt(hi)}] ({counts}, Wilson 95 %); {tail}"


def reachable_level(samples: int, z: float = 1.959963984540054) -> float:
    """The largest Wilson 95 % lower bound that ``samples`` samples can give: that of ``samples``/``samples``
    safe, ``n / (n + z^2)``."""
    return samples / (samples + z * z)


def samples_for_level(level: float, z: float = 1.959963984540054) -> int:
    """The fewest samples per cell whose all-safe Wilson 95 % lower bound reaches ``level``."""
    import math

    n = max(1, math.ceil(z * z * level / (1.0 - level)))
    while reachable_level(n, z) < level:  # round-off at the ceiling
        n += 1
    return n


def _fmt(x) -> str:
    return "  n/a" if x is None else f"{x:.3f}"


def _print_plan(p: dict) -> None:
    """The ``sweep --dry-run`` report."""
    from landing_jax.plotting.labels import sigma_text

    typer.echo(f"plan: {len(p['scenarios'])} scenario(s) x {p['samples_per_scenario']} samples = {p['samples']} "
               f"samples, seed {p['seed']}, {'/'.join(p['dtypes'])}, dt {'/'.join(f'{d:g}' for d in p['dt_s'])} s")
    for s in p["scenarios"]:
        sigma = sigma_text(s["wind_sigma"], {"turbulence_coupling": s.get("turbulence_coupling", "drag")})
        wind = f"steady wind {s['wind_steady']:g} N, {sigma}" + (
            f" (condition {s['wind_condition']})" if s["wind_condition"] else "")
        typer.echo(f"  {s['name']:22s} start {s['start']:8s} sea state {s['sea_state']}  {wind:52s} "
                   f"WDAE {'yes' if s['wdae'] else 'no ':3s}  {s['duration_s']:g} s ({s['steps']} steps)  "
                   f"{s['chunks']} chunk(s)")
    typer.echo(f"chunks: {p['chunks']} of {p['chunk_size']} samples (batches padded to {p['batch']}); "
               f"{p['chunks_saved']} already saved, {p['chunks_to_run']} to run; "
               f"{p['executables']} executable(s) to compile")
    e = p["estimate"]
    typer.echo(f"estimate (from a fixed cost per sample and step, not a measurement): compile ~{e['compile_s']:.0f} s, "
               f"run <= {e['run_s_max']:.{0 if e['run_s_max'] >= 10 else 1}f} s, "
               f"peak memory ~{e['peak_memory_mb']:.0f} MB (streamed: one chunk and one radius column in memory)")
    typer.echo("tables: landings/ (Parquet, one file per chunk)"
               + (", landings.csv" if p.get("landings_csv") else "; no landings.csv above 100000 rows unless --csv"))
    typer.echo(f"dry run: nothing run or written ({p['out']})")


@app.command()
def plot(directory: Annotated[Path, typer.Argument(help="A sweep or envelope output directory.")],
         figure_format: FormatOpt = "png", dpi: DpiOpt = 120) -> None:
    """Redraw a sweep's plots from its landings (Parquet dataset, else landings.csv) and summary.json, or an
    envelope's maps from its envelope.json (else envelope.csv)."""
    from landing_jax.montecarlo.driver import SweepError, read_landings
    from landing_jax.plotting.montecarlo import plot_sweep

    figures = _figure_format(figure_format, dpi)
    if directory.exists() and not directory.is_dir():
        fail(f"sweep directory '{directory}' is a file, not a directory")
    if (directory / "envelope.json").is_file() or (directory / "envelope.csv").is_file():
        from landing_jax.plotting.envelope import plot_envelope_directory

        try:
            paths = plot_envelope_directory(directory, *figures)
        except (OSError, ValueError, KeyError) as err:
            fail(f"cannot read the envelope in '{directory}': {err}")
        typer.echo(f"wrote {len(paths)} envelope figures to {directory}")
        return
    try:
        summary = json.loads((directory / "summary.json").read_text())
        landings = read_landings(directory)
    except FileNotFoundError as err:
        fail(f"'{directory}' is not a sweep directory: {Path(err.filename).name} is missing")
    except (ValueError, SweepError) as err:
        fail(f"cannot read the sweep in '{directory}': {err}")
    paths = plot_sweep(landings, summary, directory, *figures)
    typer.echo(f"wrote {len(paths)} figures to {directory}")


def _scenario(config: Path | None, scenario: str | None, overrides: list[str], default: str = "w1_ss2"):
    from landing_jax.montecarlo.study import load_study

    try:
        study = load_study(config, overrides)
    except ConfigError as err:
        fail(str(err))
    names = [s.name for s in study.scenarios]
    wanted = scenario or (default if default in names else names[0])
    if wanted not in names:
        fail(f"unknown scenario '{wanted}'; the study has: {', '.join(names)}")
    chosen = study.scenarios[names.index(wanted)]
    _check_stability({chosen.name: chosen.config}, allow_unstable=False)
    return chosen


ParamsOpt = Annotated[str | None, typer.Option("--params", help="Comma-separated paper names or config keys.")]
MetricOpt = Annotated[str, typer.Option("--metric", help="mean_sq_radius, mean_radius, mean_touchdown_speed, "
                                                          "fraction_within, landing_cost.")]
ScenarioOpt = Annotated[str | None, typer.Option("--scenario", help="Scenario of a study (default w1_ss2).")]


ScenariosOpt = Annotated[list[str] | None, typer.Option(
    "--scenario", help="Scenario of a study; repeat to tune over several (default w1_ss2).")]
WeightOpt = Annotated[list[str] | None, typer.Option(
    "--weight", help="NAME=W: weight of a scenario in the objective (default 1 each); repeatable.")]
SpeedRefOpt = Annotated[float, typer.Option(
    "--speed-ref", help="landing_cost: reference touchdown speed v_ref, m/s.")]
SpeedWeightOpt = Annotated[float, typer.Option(
    "--speed-weight", help="landing_cost: weight w of mean v^2 / v_ref^2 against mean r^2 / R^2.")]
AttitudeWeightOpt = Annotated[float, typer.Option(
    "--attitude-weight", help="landing_cost: weight w_a of the mean squared relative attitude at touchdown "
    "(roll, pitch, yaw) / a_ref^2; 0 (default) = no attitude term.")]
AttitudeRefOpt = Annotated[float, typer.Option(
    "--attitude-ref", help="landing_cost: reference relative attitude a_ref, deg.")]
RadiusRefOpt = Annotated[float, typer.Option(
    "--radius", help="landing_cost: reference radius R, m (and fraction_within's radius).")]


@app.command()
def sensitivity(
    config: ConfigArg = None,
    params: ParamsOpt = None,
    metric: MetricOpt = "mean_sq_radius",
    samples: Annotated[int, typer.Option("--samples", help="Samples (common random numbers).")] = 64,
    check: Annotated[bool, typer.Option("--check", help="Compare with central finite differences.")] = False,
    mode: Annotated[str, typer.Option("--mode", help="auto, forward or reverse.")] = "auto",
    radius: RadiusRefOpt = 0.2,
    speed_ref: SpeedRefOpt = 0.5,
    speed_weight: SpeedWeightOpt = 1.0,
    attitude_weight: AttitudeWeightOpt = 0.0,
    attitude_ref: AttitudeRefOpt = 10.0,
    out: Annotated[Path, typer.Option("--out", help="Output directory.")] = Path("results/sensitivity"),
    scenario: ScenarioOpt = None,
    seed: SeedOpt = None,
    set_: SetOpt = None,
    x64: X64Opt = False,
    figure_format: FormatOpt = "png",
    dpi: DpiOpt = 120,
) -> None:
    """Derivatives of a landing metric over a Monte-Carlo batch with respect to gains (jax.grad)."""
    from landing_jax.analysis.sensitivity import RAC_GAINS, run_sensitivity
    from landing_jax.plotting.analysis import plot_sensitivity
    from landing_jax.provenance import atomic_write_json

    figures = _figure_format(figure_format, dpi)
    if samples < 1:
        fail(f"--samples must be at least 1; got {samples}")
    spec = _metric_spec(metric, radius, speed_ref, speed_weight, attitude_weight, attitude_ref)
    out_dir(out)
    chosen = _scenario(config, scenario, _overrides(set_, seed, x64, config, "sensitivity"))
    names = [n.strip() for n in params.split(",") if n.strip()] if params else list(RAC_GAINS)
    status_line("compiling the metric and its gradient (about a minute the first time on 2 cores; cached "
                "afterwards) ...")
    try:
        result = run_sensitivity(chosen, names, spec, samples, check=check, mode=mode)
    except ConfigError as err:
        fail(str(err))
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "sensitivity.json", result)
    plot_sensitivity(result, out / "sensitivity.png", *figures)
    typer.echo(f"{result['metric']} = {result['value']:.6g} over {samples} samples of {result['scenario']} "
               f"({result['mode']} mode)")
    for name, g in result["gradient"].items():
        line = f"  {name:12s} p = {result['parameter_values'][name]:<10.4g} dJ/dp = {g: .4e}  " \
               f"(p/J) dJ/dp = {result['normalised'][name]: .4f}"
        if check:
            line += (f"  FD = {result['finite_difference'][name]: .4e} +- {result['fd_error_estimate'][name]:.1e} "
                     f"(h = {result['fd_step'][name]:.2e})  rel. err = {result['relative_error'][name]:.1e}")
        typer.echo(line)
    t = result["timing"]
    typer.echo(f"forward: compile {t['forward_compile_s']:.1f} s, run {t['forward_run_s']:.2f} s; gradient: "
               f"compile {t['gradient_compile_s']:.1f} s, run {t['gradient_run_s']:.2f} s; wrote {out}")
    if result["non_finite"]:
        fail(f"non-finite gradient for {', '.join(result['non_finite'])} (a sample did not land, or a kink); "
             "see sensitivity.json", code=1)
    if check and result["max_relative_error"] > result["check_tolerance"]:
        worst = max(result["relative_error"], key=result["relative_error"].get)
        fail(f"gradient check failed: max relative error {result['max_relative_error']:.2e} > "
             f"{result['check_tolerance']:.0e} ({worst}: grad {result['gradient'][worst]:.6e}, "
             f"FD {result['finite_difference'][worst]:.6e})", code=1)


@app.command("sensitivity-study")
def sensitivity_study(
    config: Annotated[Path | None, typer.Argument(
        help="Study TOML; omitted = the built-in paper study (configs/paper/fig8.toml).")] = None,
    samples: Annotated[int, typer.Option("--samples", help="Samples per scenario (common random numbers).")] = 32,
    params: ParamsOpt = None,
    check_count: Annotated[int, typer.Option(
        "--check-count", help="Per scenario, finite-difference check of the N most influential parameters.")] = 4,
    out: Annotated[Path, typer.Option("--out", help="Output directory.")] = Path("docs/studies/sensitivity"),
    seed: SeedOpt = None,
    set_: SetOpt = None,
    figure_format: FormatOpt = "png",
    dpi: DpiOpt = 120,
) -> None:
    """Normalised sensitivities of r^2, touchdown speed and landing_cost to every gain and the main physical
    parameters, for every scenario of a study (float64), checked by finite differences; table and heat map."""
    from landing_jax.analysis.studies import run_sensitivity_study, sensitivity_markdown, study_parameters
    from landing_jax.montecarlo.study import load_study
    from landing_jax.plotting.analysis import plot_sensitivity_heatmap
    from landing_jax.provenance import atomic_write_json, atomic_write_text

    figures = _figure_format(figure_format, dpi)
    for name, value, low in (("--samples", samples, 1), ("--check-count", check_count, 0)):
        if value < low:
            fail(f"{name} must be at least {low}; got {value}")
    out_dir(out)
    extra = [*_overrides(set_, seed, False, config, "sensitivity-study"), 'simulation.dtype="float64"']
    status_line("compiling the metrics and their gradients per scenario (minutes the first time on 2 cores) ...")
    try:
        study = load_study(config, extra)
        names = [n.strip() for n in params.split(",") if n.strip()] if params else study_parameters(study)
        result = run_sensitivity_study(study, samples, names, check_count=check_count,
                                       log=lambda message: typer.echo(message, err=True))
    except ConfigError as err:
        fail(str(err))
    command = "landing-jax sensitivity-study " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else \
        "landing-jax sensitivity-study"
    try:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_json(out / "sensitivity_study.json", result)
        atomic_write_text(out / "sensitivity_study.md", sensitivity_markdown(result, command))
        plot_sensitivity_heatmap(result, out / "sensitivity_heatmap.png", *figures)
    except OSError as err:
        fail(f"cannot write to '{out}': {err.strerror or err}")
    t = result["timing"]
    worst = result["max_relative_error"]
    typer.echo(f"{len(result['scenarios'])} scenario(s) x {len(result['parameters'])} parameters x "
               f"{len(result['metrics'])} metrics; max FD relative error "
               f"{'not checked' if worst is None else f'{worst:.1e}'}; "
               f"compile {t['compile_s'] + t['check_compile_s']:.1f} s, run {t['run_s'] + t['check_run_s']:.1f} s; "
               f"wrote {out}/sensitivity_study.md, .json, sensitivity_heatmap.{figures[0]}")
    from landing_jax.analysis.sensitivity import CHECK_TOLERANCE

    tolerance = CHECK_TOLERANCE["float64"]
    if worst is not None and worst > tolerance:
        fail(f"finite-difference check failed: max relative error {worst:.2e} > "
             f"{tolerance:.0e} (see sensitivity_study.md)", code=1)


def _tune_selection(config: Path | None, scenarios: list[str] | None, all_scenarios: bool, overrides: list[str]):
    """The scenarios to tune over: ``--scenario`` (repeatable), all of a study, or the default one."""
    from landing_jax.montecarlo.study import load_study

    if all_scenarios:
        if scenarios:
            fail("--all-scenarios and --scenario are exclusive")
        try:
            return list(load_study(config, overrides).scenarios)
        except ConfigError as err:
            fail(str(err))
    if not scenarios:
        return [_scenario(config, None, overrides)]
    if len(set(scenarios)) != len(scenarios):
        fail("a scenario is given twice in --scenario")
    return [_scenario(config, name, overrides) for name in scenarios]


def _weights(items: list[str] | None) -> dict[str, float]:
    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep or not name.strip():
            fail(f"--weight must be NAME=NUMBER; got '{item}'")
    return out


def _metric_spec(metric: str, radius: float, speed_ref: float, speed_weight: float, attitude_weight: float = 0.0,
                 attitude_ref_deg: float = 10.0):
    import math

    from landing_jax.analysis.sensitivity import MetricSpec

    for name, value in (("--radius", radius), ("--speed-ref", speed_ref), ("--attitude-ref", attitude_ref_deg)):
        if not value > 0:
            fail(f"{name} must be positive; got {value}")
    for name, value in (("--speed-weight", speed_weight), ("--attitude-weight", attitude_weight)):
        if not value >= 0:
            fail(f"{name} must be at least 0; got {value}")
    try:
        return MetricSpec(metric, radius=radius, speed_ref=speed_ref, speed_weight=speed_weight,
                          attitude_ref=math.radians(attitude_ref_deg), attitude_weight=attitude_weight)
    except ConfigError as err:
        fail(str(err))


@app.command()
def tune(
    config: ConfigArg = None,
    params: ParamsOpt = None,
    metric: MetricOpt = "landing_cost",
    steps: Annotated[int, typer.Option("--steps", help="Optimiser steps.")] = 20,
    samples: Annotated[int, typer.Option("--samples", help="Training samples.")] = 32,
    test_samples: Annotated[int, typer.Option("--test-samples", help="Held-out samples (0: none).")] = 256,
    learning_rate: Annotated[float, typer.Option("--learning-rate", help="Adam step in log-gain.")] = 0.05,
    out: Annotated[Path, typer.Option("--out", help="Output directory.")] = Path("results/tune"),
    scenario: ScenariosOpt = None,
    all_scenarios: Annotated[bool, typer.Option(
        "--all-scenarios", help="Tune over every scenario of the study.")] = False,
    weight: WeightOpt = None,
    radius: RadiusRefOpt = 0.2,
    speed_ref: SpeedRefOpt = 0.5,
    speed_weight: SpeedWeightOpt = 1.0,
    attitude_weight: AttitudeWeightOpt = 0.0,
    attitude_ref: AttitudeRefOpt = 10.0,
    seed: SeedOpt = None,
    set_: SetOpt = None,
    x64: X64Opt = False,
    figure_format: FormatOpt = "png",
    dpi: DpiOpt = 120,
) -> None:
    """Tune gains by gradient descent (optax Adam) inside the stability conditions; held-out statistics."""
    from landing_jax.analysis.tuning import run_tuning, tuned_study_text
    from landing_jax.config import read_keys_only, to_toml
    from landing_jax.plotting.analysis import plot_tuning_history
    from landing_jax.provenance import atomic_write_json, atomic_write_text

    figures = _figure_format(figure_format, dpi)
    for name, value in (("--steps", steps), ("--samples", samples), ("--test-samples", test_samples)):
        if value < (1 if name == "--samples" else 0):
            fail(f"{name} must be at least {1 if name == '--samples' else 0}; got {value}")
    if not learning_rate > 0:
        fail(f"--learning-rate must be positive; got {learning_rate}")
    spec = _metric_spec(metric, radius, speed_ref, speed_weight, attitude_weight, attitude_ref)
    out_dir(out)
    extra = _overrides(set_, seed, x64, config, "tune")
    chosen = _tune_selection(config, scenario, all_scenarios, extra)
    status_line("compiling the objective's gradient and the held-out evaluation (about a minute the first time "
                "on 2 cores; cached afterwards) ...")
    names = [n.strip() for n in params.split(",") if n.strip()] if params else ["k5", "k6", "k7", "k8"]
    try:
        result = run_tuning(chosen, names, spec, samples, test_samples, steps, learning_rate,
                            weights=_weights(weight), log=lambda message: typer.echo(message, err=True))
    except ConfigError as err:
        fail(str(err))
    out.mkdir(parents=True, exist_ok=True)
    tuned = result.pop("tuned_config")
    where = ", ".join(result["scenarios"])
    header = f"landing-jax: gains tuned for {result['metric']} on {where} ({steps} steps)"
    if len(chosen) == 1:
        atomic_write_text(out / "tuned.toml", to_toml(read_keys_only(tuned), header=header))
    else:  # a study: the selected scenarios with the tuned gains in the base tables
        try:
            text = tuned_study_text(config, result["tuned_gains"], header)
        except ConfigError as err:
            fail(str(err))
        atomic_write_text(out / "tuned.toml", text)
    atomic_write_json(out / "tuning.json", result)
    plot_tuning_history(result["history"], out / "tuning_history.png", result["metric"], *figures)
    typer.echo(f"tuned {', '.join(names)}: {result['initial']} -> {result['tuned']}")
    typer.echo(f"training objective {result['history'][0]['objective']:.5g} -> {result['best']['objective']:.5g} "
               f"(best at step {result['best']['step']}); {result['halvings']} step halving(s), "
               f"{result['stayed']} step(s) without a finite point")
    for name, pair in result["held_out"].items():
        for label in ("before", "after"):
            s = pair[label]
            typer.echo(f"held-out {name} {label:6s}: {result['metric']} {s['objective']:.5g}, r50 {_fmt(s['r50'])} m, "
                       f"r95 {_fmt(s['r95'])} m, median speed {_fmt(s['touchdown_speed_median'])} m/s")
    if result["stopped"]:
        fail(result["stopped"], code=1)
    typer.echo(f"wrote {out}/tuned.toml (for sweep), tuning.json, tuning_history.{figures[0]}")


@app.command("tuning-study")
def tuning_study(
    config: Annotated[Path | None, typer.Argument(
        help="Study TOML; omitted = the built-in paper study (configs/paper/fig8.toml).")] = None,
    params: Annotated[str, typer.Option("--params", help="Comma-separated gains to tune.")] = "k1,k2,k3,k4,k5,k6,k7,k8",
    metric: MetricOpt = "landing_cost",
    steps: Annotated[int, typer.Option("--steps", help="Optimiser steps.")] = 40,
    samples: Annotated[int, typer.Option("--samples", help="Training samples per scenario.")] = 16,
    eval_samples: Annotated[int, typer.Option("--eval-samples", help="Evaluation samples per scenario.")] = 1000,
    learning_rate: Annotated[float, typer.Option("--learning-rate", help="Adam step in log-gain.")] = 0.1,
    weight: WeightOpt = None,
    radius: RadiusRefOpt = 0.2,
    speed_ref: SpeedRefOpt = 0.5,
    speed_weight: SpeedWeightOpt = 1.0,
    attitude_weight: AttitudeWeightOpt = 0.0,
    attitude_ref: AttitudeRefOpt = 10.0,
    out: Annotated[Path, typer.Option("--out", help="Output directory.")] = Path("docs/studies/tuning"),
    tuned_config: Annotated[Path, typer.Option("--tuned-config", help="Where to write the tuned study.")] = Path(
        "configs/tuned/fig8_tuned.toml"),
    seed: SeedOpt = None,
    set_: SetOpt = None,
    figure_format: FormatOpt = "png",
    dpi: DpiOpt = 120,
) -> None:
    """Tune gains over every scenario of a study together, then compare every scenario before/after on
    held-out samples (paired, common random numbers); writes the tuned study and the report."""
    from landing_jax.analysis.studies import run_tuning_study, tuning_markdown
    from landing_jax.montecarlo.driver import SweepError
    from landing_jax.plotting.analysis import plot_before_after, plot_tuning_history
    from landing_jax.provenance import atomic_write_json, atomic_write_text

    figures = _figure_format(figure_format, dpi)
    for name, value, low in (("--steps", steps, 0), ("--samples", samples, 1), ("--eval-samples", eval_samples, 2)):
        if value < low:
            fail(f"{name} must be at least {low}; got {value}")
    if not learning_rate > 0:
        fail(f"--learning-rate must be positive; got {learning_rate}")
    spec = _metric_spec(metric, radius, speed_ref, speed_weight, attitude_weight, attitude_ref)
    names = [n.strip() for n in params.split(",") if n.strip()]
    out_dir(out)
    out_file(tuned_config, "--tuned-config")
    status_line("compiling the objective's gradient and the evaluation sweeps (minutes the first time on 2 cores) ...")
    try:
        report = run_tuning_study(config, names, spec, samples, steps, learning_rate, eval_samples, out,
                                  tuned_config, weights=_weights(weight),
                                  overrides=_overrides(set_, seed, False, config, "tuning-study"),
                                  log=lambda message: typer.echo(message, err=True))
    except (ConfigError, SweepError) as err:
        fail(str(err))
    except OSError as err:
        fail(f"cannot write: {err.strerror or err}")
    if report["tuning"]["stopped"]:
        fail(report["tuning"]["stopped"], code=1)
    command = "landing-jax tuning-study " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else "landing-jax tuning-study"
    tables = report.pop("landings")
    report["summaries"] = {k: v["scenarios"] for k, v in report["summaries"].items()}
    try:
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_json(out / "tuning_study.json", report)
        atomic_write_text(out / "tuning_study.md", tuning_markdown(report, command))
        plot_before_after(tables, list(report["comparison"]), out / "scatter_before_after.png", fmt=figures[0],
                          dpi=figures[1])
        plot_tuning_history(report["tuning"]["history"], out / "tuning_history.png", report["tuning"]["metric"],
                            *figures)
    except OSError as err:
        fail(f"cannot write to '{out}': {err.strerror or err}")
    for name, entry in report["comparison"].items():
        r50, w02 = entry["r50"], entry["within_0.2"]
        typer.echo(f"{name:22s} r50 {r50['before']['value']:.3f} -> {r50['after']['value']:.3f} m, "
                   f"in 0.2 m {w02['before']['value']:.3f} -> {w02['after']['value']:.3f}, "
                   f"median speed {entry['speed_median']['before']['value']:.3f} -> "
                   f"{entry['speed_median']['after']['value']:.3f} m/s")
    failed = [c["check"] for c in report["checks"] if not c["passed"]]
    typer.echo(f"wrote {tuned_config} and {out}/tuning_study.md, .json, scatter_before_after.{figures[0]}, "
               f"tuning_history.{figures[0]}")
    if failed:
        fail(f"check failed: {failed[0]}" + (f" (and {len(failed) - 1} more)" if len(failed) > 1 else ""), code=1)


@app.command()
def bench(
    quick: Annotated[bool, typer.Option("--quick", help="Fewer batch sizes, short horizons (< 5 min).")] = False,
    out: Annotated[Path, typer.Option("--out", help="Output directory.")] = Path("results/bench"),
    figure_format: FormatOpt = "png",
    dpi: DpiOpt = 120,
) -> None:
    """Throughput benchmark: the engine against NumPy, SciPy and diffrax; writes bench.json and plots."""
    from landing_jax.bench import BenchError, MissingExtra, run_bench

    figures = _figure_format(figure_format, dpi)
    out_dir(out)
    try:
        run_bench(quick, out, echo=typer.echo, figure_format=figures[0], figure_dpi=figures[1])
    except MissingExtra as err:
        fail(str(err), code=2)
    except BenchError as err:
        fail(str(err), code=1)
    except OSError as err:
        fail(f"cannot write to '{out}': {err.strerror or err}")


@app.command()
def reproduce(
    samples: Annotated[int, typer.Option("--samples", help="Samples per Fig. 8 scenario (1000: the paper's).")] = 1000,
    out: Annotated[Path, typer.Option("--out", help="Report directory.")] = Path("results/reproduce"),
    seed: Annotated[int, typer.Option("--seed", help="Master seed of every run.")] = 0,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No progress bars or stage lines.")] = False,
    figure_format: FormatOpt = "png",
    dpi: DpiOpt = 120,
) -> None:
    """Run Section 5 (RPC, RAC, Fig. 8, WDAE, paper-literal options); write DIR/report.md beside the paper's claims."""
    figures = _figure_format(figure_format, dpi)
    from landing_jax.montecarlo.driver import SweepError
    from landing_jax.reproduce import ReproduceError
    from landing_jax.reproduce import reproduce as run

    if samples < 1:
        fail(f"--samples must be at least 1; got {samples}")
    out_dir(out)
    try:
        report = run(out, samples=samples, seed=seed, progress=not no_progress,
                     log=lambda message: typer.echo(message, err=True), figure_format=figures[0],
                     figure_dpi=figures[1])
    except (ConfigError, ReproduceError, SweepError) as err:
        fail(str(err))
    except OSError as err:
        fail(f"cannot write to '{out}': {err.strerror or err}")
    for row in report["claims"]:
        typer.echo(f"{row['verdict']:15s} {row['id']}")
    typer.echo(f"wrote {out}/report.md, report.json{', report.html' if report['html'] else ''} and "
               f"{len(report['figures'])} figures in {report['timing']['total_s']:.0f} s")


@app.command()
def rao(
    out: Annotated[Path, typer.Option("--out", help="Table to write (.npz or .csv).")] = Path("box_hull_rao.npz"),
    panel: Annotated[float, typer.Option("--panel", help="Largest panel side, m.")] = 0.5,
    roll_damping: Annotated[float, typer.Option(
        "--roll-damping", help="Viscous roll damping, fraction of critical.")] = 0.08,
) -> None:
    """Regenerate the default vessel's response operators with Capytaine (optional extra: hydro)."""
    from landing_jax.hydro import HydroUnavailable, write_rao_table

    out_file(out)
    try:
        write_rao_table(out, panel, roll_damping, echo=typer.echo)
    except (HydroUnavailable, ValueError) as err:
        fail(str(err))
    except OSError as err:
        fail(f"cannot write to '{out}': {err.strerror or err}")

def use_host_devices() -> None:
    """One XLA host device per CPU core, so a sweep's sample axis is sharded over every core.

    Set before JAX initialises its backend (importing JAX does not). Keeps an ``XLA_FLAGS`` that already
    sets the device count; ``LANDING_JAX_HOST_DEVICES=N`` chooses N (1 disables the sharding). Results
    are bitwise identical whatever the count (tests/test_sharding.py).
    """
    import os

    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" in flags:
        return
    count = os.environ.get("LANDING_JAX_HOST_DEVICES") or str(min(os.cpu_count() or 1, 8))
    if count.isdigit() and int(count) > 1:
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={count}".strip()


config_app = typer.Typer(no_args_is_help=True, help="The configuration: the effective one, and the reference.")
app.add_typer(config_app, name="config")


@config_app.command("show")
def config_show(
    config: ConfigArg = None,
    seed: SeedOpt = None,
    set_: SetOpt = None,
    x64: X64Opt = False,
) -> None:
    """Print the effective configuration (the default, CONFIG, then --set) as TOML, with each key's unit and
    meaning; keys that differ from the default are marked (set), keys no active model reads (not read here)."""
    from landing_jax.config_reference import show_text

    typer.echo(show_text(_config(config, set_, seed, x64, command="config show")), nl=False)


def _write_reference(out: Path | None) -> None:
    from landing_jax.config_reference import reference_markdown
    from landing_jax.provenance import atomic_write_text

    text = reference_markdown()
    if out is None:
        typer.echo(text, nl=False)
        return
    out_file(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out, text)
    except OSError as err:
        fail(f"cannot write to '{out}': {err.strerror or err}")
    typer.echo(f"wrote {out} ({text.count(chr(10))} lines)")


OutFileOpt = Annotated[Path | None, typer.Option("--out", help="Markdown file to write (default: print it).")]


@config_app.command("reference")
def config_reference_command(out: OutFileOpt = None) -> None:
    """The configuration reference: every key with its type, default, unit, range, when it is read and what it
    means (Markdown; the docs' reference/config.md)."""
    _write_reference(out)


@app.command("config-reference")
def config_reference_alias(out: OutFileOpt = None) -> None:
    """The configuration reference (the same as `landing-jax config reference`)."""
    _write_reference(out)


@app.command("cache")
def cache_command(
    action: Annotated[str, typer.Argument(help="info (location, entries, size) or clear.")] = "info",
) -> None:
    """Show (info) or empty (clear) the compilation cache used by every command (JAX's persistent cache and
    the executable store)."""
    from landing_jax import cache

    if action not in ("info", "clear"):
        fail(f"unknown cache action '{action}'; use info or clear")
    if action == "clear":
        freed = cache.clear(_CACHE_DIR)
        typer.echo(f"cleared {_CACHE_DIR}: {freed / 2**20:.1f} MB freed" if _CACHE_DIR else "cache is off")
        return
    data = cache.info(_CACHE_DIR)
    if not data["enabled"]:
        typer.echo("cache: off (--no-cache or LANDING_JAX_CACHE_DIR=off)")
        return
    typer.echo(f"cache: {data['path']}\nentries: {data['entries']}\nexecutables: {data['executables']} "
               f"(stored whole, loaded without tracing)\nsize: {data['bytes'] / 2**20:.1f} MB")


def main() -> None:  # pragma: no cover
    """Console entry point: ``landing-jax``."""
    use_host_devices()
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
