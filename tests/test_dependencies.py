"""The import graph against pyproject.toml: everything the default path imports is a base dependency, and
every optional import is declared in the extra that its one-line message names.

`.ci/run` checks the same dynamically: it installs the package with no extras in a fresh virtual environment,
runs the README's first command there and imports every module of ``landing_jax`` (``tests/import_all.py``).
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "landing_jax"

# Import names whose distribution has another name, or that come with a base dependency.
DISTRIBUTION = {"tomli_w": "tomli-w", "jaxlib": "jax", "yaml": "pyyaml"}
# Imports inside ``try: ... except ImportError`` whose absence only skips a by-product.
GUARDED = {"markdown_it": "reproduce.py's HTML copy of report.md (markdown-it-py comes with typer's rich)"}
# Modules that exist for an extra only (a baseline of `landing-jax bench`): they may import it at module level.
EXTRA_MODULES = {"baselines/diffrax_loop.py": "bench", "baselines/scipy_loop.py": "bench"}
# Optional imports inside functions: import name -> (extra, the distribution of that extra that provides it).
OPTIONAL = {"ray": ("ray", "ray"), "capytaine": ("hydro", "capytaine"), "xarray": ("hydro", "capytaine"),
            "numba": ("bench", "numba"), "diffrax": ("bench", "diffrax"), "equinox": ("bench", "diffrax"),
            "scipy": ("bench", "scipy")}


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def _name(requirement: str) -> str:
    return re.split(r"[\s<>=!~;\[]", requirement, maxsplit=1)[0].lower()


def _imports() -> list[tuple[str, str, bool]]:
    """(module path relative to the package, top-level import name, at module level) of every third-party import."""
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        top = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                first = name.split(".")[0]
                if first in sys.stdlib_module_names or first == "landing_jax" or first == "tomli":
                    continue  # tomli: the Python < 3.11 fallback of tomllib, a conditional base dependency
                out.append((path.relative_to(PACKAGE).as_posix(), first, id(node) in top))
    return out


def test_every_import_is_a_base_dependency_or_declared_in_its_extra():
    project = _pyproject()["project"]
    base = {_name(r) for r in project["dependencies"]}
    extras = {k: {_name(r) for r in v} for k, v in project["optional-dependencies"].items()}
    found = _imports()
    assert len(found) > 50
    for module, name, module_level in found:
        dist = DISTRIBUTION.get(name, name).lower()
        if dist in base:
            continue
        if module_level:
            extra = EXTRA_MODULES.get(module)
            assert extra is not None, f"landing_jax/{module} imports {name} at module level; it is no base dependency"
            assert OPTIONAL[name][1] in extras[extra], f"[{extra}] does not install {name} ({module})"
            continue
        if name in GUARDED:
            assert "except ImportError" in (PACKAGE / module).read_text()
            continue
        assert name in OPTIONAL, f"landing_jax/{module} imports {name}, which is neither a base dependency nor a " \
                                 "declared optional one"
        extra, provider = OPTIONAL[name]
        assert provider in extras[extra], f"[{extra}] does not install {provider} (for {name} in {module})"


def test_the_sweeps_dataset_writer_is_a_base_dependency():
    """The first-run failure this guards: every sweep writes Parquet, so pyarrow must come with `pip install .`."""
    base = {_name(r) for r in _pyproject()["project"]["dependencies"]}
    assert "pyarrow" in base
    driver = (PACKAGE / "montecarlo" / "driver.py").read_text()
    assert "import pyarrow" in driver


def test_extra_messages_name_their_extra():
    """Each optional feature's one-line refusal names the extra that installs it, and that extra exists."""
    from landing_jax import bench, hydro

    extras = _pyproject()["project"]["optional-dependencies"]
    assert bench.EXTRA in extras and hydro.HYDRO_EXTRA in extras
    ray_sweep = (PACKAGE / "montecarlo" / "ray_sweep.py").read_text()
    assert "pip install 'landing-jax[ray]'" in ray_sweep and "ray" in extras


def test_import_all_script_imports_every_module():
    """tests/import_all.py (which .ci/run runs with the base dependencies only) imports every module."""
    import subprocess

    result = subprocess.run([sys.executable, str(ROOT / "tests" / "import_all.py"), str(PACKAGE), *EXTRA_MODULES],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    expected = len(list(PACKAGE.rglob("*.py"))) - len(EXTRA_MODULES)
    assert f"imported {expected} modules" in result.stdout


def test_ci_skips_exactly_the_extra_only_modules():
    ci = (ROOT / ".ci" / "run").read_text()
    assert "tests/import_all.py" in ci
    assert " ".join(EXTRA_MODULES) in ci
