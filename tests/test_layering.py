"""The package's layering (``landing_jax/_layers.py``, docs/development.md) on its import graph.

Module-level and function-level imports count alike: the graph has no cycle, no module imports a higher
layer, and every module has a layer (a new module must be placed). The checks are shown to fail on
synthetic graphs.
"""

from __future__ import annotations

from pathlib import Path

from landing_jax import _layers as layers

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "landing_jax"


def _graph():
    return layers.import_graph(PACKAGE)


def test_the_import_graph_is_read_whole():
    graph = _graph()
    assert set(graph) == set(layers.modules(PACKAGE)) and len(graph) > 60
    # a function-level import, a relative-free "from landing_jax import x" and a module-level import
    assert "landing_jax.analysis.tuning" in graph["landing_jax.analysis.studies"]
    assert "landing_jax.config" in graph["landing_jax.montecarlo.driver"]
    assert "landing_jax.control.registry" in graph["landing_jax.closed_loop.control"]


def test_the_import_graph_has_no_cycle():
    found = layers.cycles(_graph())
    assert not found, "import cycles: " + "; ".join(" -> ".join(c) for c in found)


def test_no_module_imports_a_higher_layer():
    found = layers.upward_edges(_graph())
    assert not found, "imports of a higher layer:\n" + "\n".join(found)


def test_every_module_has_a_layer():
    missing = layers.unassigned(layers.modules(PACKAGE))
    assert not missing, f"modules without a layer (add them to landing_jax/_layers.py LAYERS): {missing}"


def test_the_checks_report_a_cycle_an_upward_edge_and_a_module_without_a_layer():
    table = (("low", "", ("pkg.a", "pkg.b")), ("high", "", ("pkg.top.*",)))
    graph = {"pkg.a": {"pkg.b": 3}, "pkg.b": {"pkg.a": 7, "pkg.top.x": 9}, "pkg.top.x": {"pkg.top.x": 1},
             "pkg.top": {}, "pkg.c": {"pkg.a": 2}}
    assert layers.cycles(graph) == [["pkg.a", "pkg.b", "pkg.a"], ["pkg.top.x", "pkg.top.x"]]
    assert layers.upward_edges(graph, table) == [
        "pkg.b (layer 0, low) imports pkg.top.x (layer 1, high) (line 9)"]
    assert layers.unassigned(graph, table) == ["pkg.c"]
    assert layers.cycles({"a": {"b"}, "b": {"c"}, "c": {"d"}, "d": {"b"}}) == [["b", "c", "d", "b"]]
    assert layers.cycles({"a": {"b"}, "b": set()}) == []


def test_a_module_entry_beats_its_package_and_the_loop_stages_have_the_loop_layer():
    names = [name for name, _, _ in layers.LAYERS]
    assert names[layers.layer_of("landing_jax.analysis.criteria")] == "base"
    assert names[layers.layer_of("landing_jax.analysis.tuning")] == "analysis"
    assert names[layers.layer_of("landing_jax.analysis")] == "analysis"
    assert layers.layer_of("landing_jax.closed_loop.rollout") == layers.layer_of("landing_jax.closed_loop") == \
        names.index("closed loop")
    assert layers.layer_of("landing_jax.unknown") is None


def test_the_development_guide_shows_the_layer_table():
    assert layers.layer_table() in (ROOT / "docs" / "development.md").read_text()
