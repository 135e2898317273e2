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


FIRST_COMMAND = "python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/landing-jax sweep --out results"


def _bash_blocks(text: str) -> list[str]:
    import re

    return [block.strip() for block in re.findall(r"```bash\n(.*?)```", text, re.S)]


def test_readme_first_block_is_the_main_job_without_extras_and_ci_runs_it_from_there():
    """.ci/run reads the main job from the README's first bash block (not a copy) and runs it on its own."""
    readme = (ROOT / "README.md").read_text()
    blocks = _bash_blocks(readme)
    assert blocks[0] == FIRST_COMMAND
    assert "[" not in blocks[0].split("pip install", 1)[1].split("&&")[0]  # no extras
    assert blocks[1].endswith(".venv/bin/python -m pytest -q -n 2 --dist loadfile")
    ci = (ROOT / ".ci" / "run").read_text()
    assert "readme_block 0" in ci and FIRST_COMMAND not in ci
    assert "results/summary.json" in ci


def test_readme_is_a_users_page():
    readme = (ROOT / "README.md").read_text()
    import re

    assert len(readme.splitlines()) <= 300
    assert not re.search(r"\bissue \d+|SEAM\.md", readme, re.I)
    for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", readme):  # relative links and images exist
        assert (ROOT / target).exists(), target
