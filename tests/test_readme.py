"""The README's test command is the one CI runs."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    command = ('python3 -m venv .venv && .venv/bin/pip install -q -e ".[test]" && '
               '.venv/bin/python -m pytest -q -n 2 --dist loadfile')
    assert command in readme
    assert command in ci
