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


def main() -> None:  # pragma: no cover
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
