"""The package's import graph has no circles (issue 29, Build 6).

Every import of a shiplift_cli module counts, at the top of a module or inside a function: a
lazy import still makes the two modules depend on each other, and the circle only hides until
someone moves the import up. The strongly connected components come from scipy's csgraph.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

PKG = Path(__file__).resolve().parents[1] / "shiplift_cli"


def _module(p: Path) -> str:
    parts = list(p.relative_to(PKG.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _targets(node, here: str, is_pkg: bool, modules) -> list[str]:
    """The shiplift_cli modules an import statement loads (a submodule where it names one)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name in modules]
    base = here.split(".") if is_pkg else here.split(".")[:-1]
    if node.level > 1:
        base = base[:len(base) - (node.level - 1)]
    pkg = ".".join(base + ([node.module] if node.module else [])) if node.level else node.module
    out = [f"{pkg}.{a.name}" if f"{pkg}.{a.name}" in modules else pkg for a in node.names]
    return [t for t in out if t in modules]


def import_graph() -> tuple[list[str], set[tuple[str, str]]]:
    files = {_module(p): p for p in sorted(PKG.rglob("*.py"))}
    edges = set()
    for m, p in files.items():
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                edges |= {(m, t) for t in _targets(node, m, p.name == "__init__.py", files)
                          if t != m}
    return list(files), edges


def test_the_helper_sees_a_circle_through_a_lazy_import(tmp_path):
    """The graph builder itself: a lazy import back is an edge like any other."""
    tree = ast.parse("def f():\n    from ._b import g\n")
    (node,) = [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    mods = {"shiplift_cli.x._a", "shiplift_cli.x._b"}
    assert _targets(node, "shiplift_cli.x._a", False, mods) == ["shiplift_cli.x._b"]


def test_no_import_circles():
    names, edges = import_graph()
    assert len(names) > 100 and len(edges) > 300  # the whole package was read
    ix = {n: i for i, n in enumerate(names)}
    rows, cols = zip(*((ix[a], ix[b]) for a, b in edges), strict=True)
    g = csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(names), len(names)))
    _, label = connected_components(g, directed=True, connection="strong")
    circles = [sorted(n for n, lab in zip(names, label, strict=True) if lab == c)
               for c in np.flatnonzero(np.bincount(label) > 1)]
    assert not circles, f"import circles: {circles}"


MAX_LINES = 120


def long_functions(roots) -> list[tuple[int, str]]:
    """Functions over MAX_LINES lines (``def`` to last line) in the .py files under ``roots``,
    except one whose ``def`` line carries a ``# long: <reason>`` comment."""
    out = []
    for root in roots:
        for p in sorted(Path(root).rglob("*.py")):
            lines = p.read_text().splitlines()
            for node in ast.walk(ast.parse("\n".join(lines))):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    n = node.end_lineno - node.lineno + 1
                    if n > MAX_LINES and "# long:" not in lines[node.lineno - 1]:
                        out.append((n, f"{p.name}:{node.lineno} {node.name}"))
    return out


def test_the_length_check_sees_a_long_function(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_LINES))
    (tmp_path / "m.py").write_text(f"def f():\n{body}\n\n\ndef g():  # long: a table\n{body}\n")
    assert [name for _, name in long_functions([tmp_path])] == ["m.py:1 f"]


def test_no_function_over_120_lines():
    """Issue 29: a function a reader can hold in their head, or a written reason."""
    assert long_functions([PKG, PKG.parent / "commands"]) == []


def test_plant_sits_below_the_loop_and_both_plants_meet_its_protocol():
    """plant/ imports nothing of what drives it, and the simulated and the hardware plant are
    both a plant.Plant (the loop talks to nothing else)."""
    import numpy as np

    from shiplift_cli.control.compensation import load_rig
    from shiplift_cli.hw.ship_plant import HardwarePlant
    from shiplift_cli.plant import Plant, SimPlant

    names, edges = import_graph()
    above = ("shiplift_cli.control", "shiplift_cli.demo", "shiplift_cli.hw", "shiplift_cli.nav",
             "shiplift_cli.vision", "shiplift_cli.batch")
    up = sorted((a, b) for a, b in edges
                if a.startswith("shiplift_cli.plant") and b.startswith(above))
    assert not up, up
    assert any(a.startswith("shiplift_cli.control") and b.startswith("shiplift_cli.plant")
               for a, b in edges)  # the check reads the real edges
    rig = load_rig()
    sim = SimPlant(rig, rig.arm.q_home, np.random.default_rng(0))
    hw = HardwarePlant(object(), object(), rig.geom, rig.rate)
    assert isinstance(sim, Plant) and isinstance(hw, Plant)
    assert sim.scores_truth and not hw.scores_truth

    class NoTick:  # a plant without tick() is not one
        scores_truth, legs_true = True, np.zeros(6)
        start = platform = arm_q = arm_command = gripper = q_true = qd_true = None

    assert not isinstance(NoTick(), Plant)
