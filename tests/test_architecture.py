"""The house: every import runs down a floor (or stays inside its package), and no circles.

Floors, from the ground up: the generic pieces (``body``, ``cameras``, ``fitness``, the
``optimizers`` zoo, which never imports mocap_gym), then ``rendering``, ``datasets``, the
``problem`` layer, its users ``envs`` and ``tracking`` (side by side, neither importing the
other), and ``bench`` on top. Function-level imports count too.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FLOORS = {
    "_values": -1,  # shared value checks, below everything
    "body": 0,
    "cameras": 0,
    "fitness": 0,
    "rendering": 1,
    "datasets": 2,
    "problem": 3,
    "envs": 4,
    "tracking": 4,
    "bench": 5,
    "data": 5,  # the `python -m mocap_gym.data` command line
}


def _imports(path: Path) -> set[str]:
    """Modules imported anywhere in ``path``, except inside a module ``__getattr__`` (a
    package's lazily imported names)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    shims = {
        id(n)
        for f in tree.body
        if isinstance(f, ast.FunctionDef) and f.name == "__getattr__"
        for n in ast.walk(f)
    }
    out = set()
    for node in ast.walk(tree):
        if id(node) in shims:
            continue
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def _package_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] == "optimizers":
        return "optimizers"
    if parts[0] == "mocap_gym" and len(parts) > 1:
        return parts[1]
    return None


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for top in ("mocap_gym", "optimizers"):
        for f in (ROOT / top).rglob("*.py"):
            rel = f.relative_to(ROOT).with_suffix("").parts
            if rel == ("mocap_gym", "__init__"):
                continue  # the package's lazy re-exports of the stable names
            src = "optimizers" if top == "optimizers" else rel[1]
            if src.endswith("__main__"):
                continue
            for m in _imports(f):
                dst = _package_of(m)
                if dst and dst != src:
                    graph.setdefault(src, set()).add(dst)
    return graph


def test_optimizers_never_import_mocap_gym():
    assert "mocap_gym" not in str(sorted(_graph().get("optimizers", set())))
    assert not {d for d in _graph().get("optimizers", set()) if d != "optimizers"}


def test_every_import_runs_down_a_floor():
    up = []
    for src, dsts in _graph().items():
        if src == "optimizers":
            continue
        assert src in FLOORS, f"package mocap_gym.{src} has no floor; add it to FLOORS"
        for dst in dsts:
            if dst == "optimizers":
                continue  # the zoo is a ground floor of its own
            if FLOORS[dst] >= FLOORS[src]:
                up.append(f"{src} -> {dst}")
    assert not up, f"imports that do not run down a floor: {sorted(up)}"


def test_no_circles_between_modules_of_the_zoo():
    """Inside ``optimizers``, module-level imports form no circle (registry <-> hierarchical)."""
    mods: dict[str, set[str]] = {}
    for f in (ROOT / "optimizers").glob("*.py"):
        tree = ast.parse(f.read_text(encoding="utf-8"))
        names = set()
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.ImportFrom)
                and node.module
                and node.module.startswith("optimizers.")
            ):
                names.add(node.module.split(".")[1])
        mods[f.stem] = names - {f.stem}

    def reach(a: str, seen: set[str]) -> set[str]:
        for b in mods.get(a, ()):
            if b not in seen:
                seen.add(b)
                reach(b, seen)
        return seen

    circles = sorted(a for a in mods if a != "__init__" and a in reach(a, set()))
    assert not circles, f"modules of optimizers/ in an import circle: {circles}"
