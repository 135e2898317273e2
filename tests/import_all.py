"""Import every module of ``landing_jax`` (but the extra-only modules named on the command line).

Run by ``.ci/run`` in the README's first-run environment, which has the base dependencies only, and by
``tests/test_dependencies.py``: ``python tests/import_all.py PACKAGE_DIR [SKIPPED_MODULE ...]``.
"""

import importlib
import pathlib
import sys

root = pathlib.Path(sys.argv[1])
skip = set(sys.argv[2:])
count = 0
for path in sorted(root.rglob("*.py")):
    rel = path.relative_to(root).as_posix()
    if rel in skip:
        continue
    name = ".".join(["landing_jax", *rel[:-3].split("/")]).removesuffix(".__init__")
    importlib.import_module(name)
    count += 1
print(f"imported {count} modules of landing_jax with the base dependencies")
