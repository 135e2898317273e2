"""``landing-jax``: command-line entry point. Thin: parsing and error reporting only."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from landing_jax.config import ConfigError, load_config

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Monte-Carlo engine for quadrotor landing on a vessel (saturated adaptive SMC).")

ConfigArg = Annotated[Path | None, typer.Argument(help="TOML config; omitted = the built-in default.")]
SetOpt = Annotated[list[str] | None, typer.Option("--set", help="Override a key: section.key=value.")]
SeedOpt = Annotated[int | None, typer.Option("--seed", help="Master seed (default: simulation.seed).")]
X64Opt = Annotated[bool, typer.Option("--x64", help="Run in float64 (same as simulation.dtype=float64).")]


@app.callback()
def _root() -> None:
    """Monte-Carlo engine for quadrotor landing on a vessel (saturated adaptive SMC)."""


def fail(message: str, code: int = 2) -> None:
    """Print a one-line error and exit with ``code``."""
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def _config(config: Path | None, overrides: list[str] | None, seed: int | None, x64: bool):
    extra = list(overrides or [])
    if seed is not None:
        extra.append(f"simulation.seed={seed}")
    if x64:
        extra.append('simulation.dtype="float64"')
    try:
        return load_config(config, extra)
    except ConfigError as err:
        fail(str(err))


@app.command()
def simulate(
    config: ConfigArg = None,
    out: Annotated[Path, typer.Option("--out", help="Output directory.")] = Path("results/simulate"),
    seed: SeedOpt = None,
    set_: SetOpt = None,
    x64: X64Opt = False,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip the PNG figures.")] = False,
) -> None:
    """Run one trajectory; write trajectory.npz, summary.json and figures to --out."""
    cfg = _config(config, set_, seed, x64)
    from landing_jax.simulate import simulate as run

    try:
        summary = run(cfg, out, plots=not no_plots)
    except OSError as err:
        fail(f"cannot write to '{out}': {err.strerror or err}")
    shown = {k: summary[k] for k in ("status", "final_relative_position", "touchdown") if k in summary}
    typer.echo(json.dumps(shown))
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
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No progress bar.")] = False,
) -> None:
    """Monte-Carlo sweep: N samples per scenario; writes landings.csv, summary.json and plots to --out."""
    from landing_jax.montecarlo.driver import SweepError, plan, run_sweep
    from landing_jax.montecarlo.study import load_study

    extra = list(set_ or [])
    if seed is not None:
        extra.append(f"simulation.seed={seed}")
    if x64:
        extra.append('simulation.dtype="float64"')
    for name, value in (("--samples", samples), ("--chunk-size", chunk_size)):
        if value is not None and value < 1:
            fail(f"{name} must be at least 1; got {value}")
    try:
        study = load_study(config, extra, samples=samples, chunk_size=chunk_size)
    except ConfigError as err:
        fail(str(err))
    try:
        summary = run_sweep(study, out, resume=resume, progress=not no_progress, plots=not no_plots)
    except SweepError as err:
        fail(str(err))
    except KeyboardInterrupt:
        done = sum(1 for c in plan(study)
                   if (out / "chunks" / c["scenario"] / f"chunk_{c['chunk']:06d}.npz").exists())
        typer.echo(f"interrupted: {done} of {len(plan(study))} chunks saved in {out}; rerun with --resume",
                   err=True)
        raise typer.Exit(130) from None
    except OSError as err:
        fail(f"cannot write to '{out}': {err.strerror or err}")
    for name, s in summary["scenarios"].items():
        within = s["within"]
        typer.echo(f"{name:22s} landed {s['landed']:5d}/{s['samples']:<5d} diverged {s['diverged']:3d} "
                   f"r50 {_fmt(s['r50'])} m  r95 {_fmt(s['r95'])} m  "
                   f"in 0.2 m {_fmt(within['0.2']['fraction'])}  in 0.45 m {_fmt(within['0.45']['fraction'])}")
    t = summary["timing"]
    n_figures = len(summary.get("figures", []))
    typer.echo(f"wrote {out}/landings.csv, {out}/summary.json and {n_figures} figures "
               f"(compile {t['compile_s']:.1f} s for {t['executables']} executable(s), "
               f"run {t['run_s']:.1f} s, wall {t['wall_s']:.1f} s)")


def _fmt(x) -> str:
    return "  n/a" if x is None else f"{x:.3f}"


@app.command()
def plot(directory: Annotated[Path, typer.Argument(help="A sweep output directory.")]) -> None:
    """Redraw a sweep's plots from its landings.csv and summary.json."""
    from landing_jax.montecarlo.driver import SweepError, read_landings_csv
    from landing_jax.plotting.montecarlo import plot_sweep

    try:
        summary = json.loads((directory / "summary.json").read_text())
        landings = read_landings_csv(directory / "landings.csv")
    except FileNotFoundError as err:
        fail(f"'{directory}' is not a sweep directory: {Path(err.filename).name} is missing")
    except (ValueError, SweepError) as err:
        fail(f"cannot read the sweep in '{directory}': {err}")
    paths = plot_sweep(landings, summary, directory)
    typer.echo(f"wrote {len(paths)} figures to {directory}")


def main() -> None:  # pragma: no cover
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
