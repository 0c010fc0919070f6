"""The layers of docs/design.md hold in the imports: each package imports only from the layers
above it, and no CLI command imports another."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "jaxnav"

# Layer of each top-level module or package of jaxnav (docs/design.md, "Layers").
LAYER = {
    "transforms": 1,
    "_linalg": 1,
    "_units": 1,
    "_model": 2,
    "_spaces": 2,
    "filters": 3,
    "learn": 4,
    "ins": 5,
    "nav": 6,
    "io": 7,
    "pipeline": 8,
    "cli": 9,
}
# io is pure NumPy: of the library above it, it uses only the filter registry's names. A
# trajectory from a KF-GINS .nav truth (ins/_motion.py) reads the file with io's reader, lazily
# inside load_nav_trajectory, so that the one .nav parser serves everything (docs/design.md).
ALLOWED_EXTRA = {("io", "filters"), ("ins", "io")}


def _unit(path: Path) -> str:
    rel = path.relative_to(ROOT)
    return rel.parts[0].removesuffix(".py")


def _imports(path: Path) -> set[str]:
    """The jaxnav units (top-level modules/packages) a file imports, absolute or relative."""
    tree = ast.parse(path.read_text())
    pkg = ["jaxnav", *path.relative_to(ROOT).parts[:-1]]  # the file's package
    out = set()
    for node in ast.walk(tree):
        mods = []
        if isinstance(node, ast.ImportFrom):
            base = pkg[: len(pkg) - (node.level - 1)] if node.level else []
            if node.module:
                mods.append(base + node.module.split("."))
            else:
                mods += [base + [a.name] for a in node.names]
        elif isinstance(node, ast.Import):
            mods += [a.name.split(".") for a in node.names]
        out.update(m[1] for m in mods if len(m) > 1 and m[0] == "jaxnav")
    return {u for u in out if u in LAYER}


FILES = [p for p in ROOT.rglob("*.py") if _unit(p) in LAYER]


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_respect_the_layers(path):
    me = _unit(path)
    bad = [u for u in _imports(path) if u != me and LAYER[u] > LAYER[me] and (me, u) not in ALLOWED_EXTRA]
    assert not bad, f"{path.relative_to(ROOT)} (layer {LAYER[me]}) imports {bad}"


def test_no_command_imports_another():
    commands = {p.stem for p in (ROOT / "cli").glob("_*.py")} - {"_tables"}
    for p in (ROOT / "cli").glob("_*.py"):
        tree = ast.parse(p.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                names = [node.module] if node.module else [a.name for a in node.names]
                assert not (set(names) & (commands - {p.stem})), f"{p.name} imports {names}"


def test_the_layer_check_sees_imports():
    """The checker is not vacuous: it finds the imports it must find."""
    assert {"filters", "ins", "_model"} <= _imports(ROOT / "nav" / "_problem.py")
    assert "pipeline" in _imports(ROOT / "cli" / "_run.py")
    assert "_model" in _imports(ROOT / "filters" / "_scan.py")


@pytest.mark.parametrize("package", ["ins", "nav", "filters", "learn", "pipeline"])
def test_packages_re_export_every_public_name(package):
    """One re-export style: each package lists its modules' ``__all__`` names explicitly."""
    import importlib

    pkg = importlib.import_module(f"jaxnav.{package}")
    for p in sorted((ROOT / package).glob("_*.py")):
        mod = importlib.import_module(f"jaxnav.{package}.{p.stem}")
        missing = [n for n in getattr(mod, "__all__", ()) if not hasattr(pkg, n)]
        assert not missing, f"jaxnav.{package} does not re-export {missing} of {p.stem}"
    text = (ROOT / package / "__init__.py").read_text()
    assert "import *" not in text
