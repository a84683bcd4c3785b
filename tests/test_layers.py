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


#: Third-party libraries too slow to load for every command (issue 29, Build 6). A project
#: module that loads one at its top (itself, or through the project modules it imports at its
#: top, or its packages' __init__) may be imported inside a function; every other import of a
#: project module sits at the top of the module, where a reader sees the dependency.
HEAVY = frozenset({"torch", "open3d", "cv2", "onnxruntime", "onnx", "safetensors", "dask",
                   "distributed", "pyrealsense2", "foxglove", "matplotlib", "skimage"})


def _top_imports(pkg: Path):
    """Per module: (third-party roots, project modules) its top-level statements import."""
    def module(p: Path) -> str:
        parts = list(p.relative_to(pkg.parent).with_suffix("").parts)
        return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)

    files = {module(p): p for p in sorted(pkg.rglob("*.py"))}
    out = {}
    for m, p in files.items():
        third, own = set(), {".".join(m.split(".")[:i]) for i in range(1, m.count(".") + 1)}
        for stmt in ast.parse(p.read_text(encoding="utf-8")).body:
            for node in ast.walk(stmt) if isinstance(stmt, (ast.If, ast.Try)) else [stmt]:
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    mine = _targets(node, m, p.name == "__init__.py", files)
                    own |= set(mine)
                    if not mine and not getattr(node, "level", 0):
                        names = [a.name for a in node.names] if isinstance(node, ast.Import) \
                            else [node.module or ""]
                        third |= {n.split(".")[0] for n in names}
        out[m] = (third, own & set(files) - {m})
    return files, out


def lazy_light_imports(pkg: Path) -> list[str]:
    """Imports of project modules inside functions whose target loads no HEAVY library."""
    files, top = _top_imports(pkg)
    memo: dict[str, bool] = {}

    def heavy(m, seen=()):
        if m not in memo:
            third, own = top[m]
            memo[m] = bool(third & HEAVY) or any(heavy(x, seen + (m,)) for x in own
                                                   if x not in seen)
        return memo[m]

    bad = []
    for m, p in files.items():
        for fn in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    mods = _targets(node, m, p.name == "__init__.py", files)
                    if mods and not any(heavy(x) for x in mods):
                        bad.append(f"{p.relative_to(pkg.parent)}:{node.lineno} {', '.join(mods)}")
    return bad


def test_the_import_check_sees_a_lazy_light_import(tmp_path):
    pkg = tmp_path / "shiplift_cli"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "light.py").write_text("import json\n")
    (pkg / "heavy.py").write_text("import cv2\n")
    (pkg / "user.py").write_text("def f():\n    from . import heavy\n\n\n"
                                 "def g():\n    from .light import x\n")
    assert lazy_light_imports(pkg) == ["shiplift_cli/user.py:6 shiplift_cli.light"]


def test_project_imports_sit_at_the_top_unless_they_load_a_heavy_library():
    assert lazy_light_imports(PKG) == []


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
