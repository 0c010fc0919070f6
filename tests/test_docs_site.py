"""The documentation site's sources, checked without building it (``mkdocs build --strict`` in
.ci/run builds it): the README's first commands are the ones CI runs, every page of the nav
exists, and the API reference's symbol lists are every re-export of each package's __init__."""

from __future__ import annotations

import ast
import importlib.util
import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("jaxnav", "jaxnav.nav", "jaxnav.ins", "jaxnav.learn", "jaxnav.io", "jaxnav.pipeline")


def _hooks():
    spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs" / "hooks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_starts_with_the_commands_ci_runs():
    readme = (ROOT / "README.md").read_text().splitlines()
    assert readme[:2] == ["# jaxnav", ""]
    assert readme[2] == "```bash"
    end = readme.index("```", 3)
    commands = readme[3:end]
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert commands, "the README's first code block is empty"
    for command in commands:
        assert command in ci, f"README command {command!r} is not a line of .ci/run"


def _nav_pages(nav):
    for entry in nav:
        value = next(iter(entry.values())) if isinstance(entry, dict) else entry
        if isinstance(value, list):
            yield from _nav_pages(value)
        else:
            yield value


def test_every_nav_page_exists():
    config = yaml.load((ROOT / "mkdocs.yml").read_text(), Loader=yaml.BaseLoader)
    generated = {"changelog.md": "CHANGELOG.md", "benchmark-scripts.md": "benchmarks/README.md"}
    pages = list(_nav_pages(config["nav"]))
    assert len(pages) > 20
    for page in pages:
        if page.startswith("notebooks/"):
            path = ROOT / page
        elif page in generated:
            path = ROOT / generated[page]
        else:
            path = ROOT / "docs" / page
        assert path.is_file(), f"mkdocs.yml nav names {page}, but {path} does not exist"


def _reexports(package: str) -> list[str]:
    """A package's public names, read from its __init__'s source: ``__all__`` where it has one,
    else its ``from .x import Y as Y`` re-exports."""
    init = ROOT.joinpath(*package.split(".")) / "__init__.py"
    names = []
    for node in ast.parse(init.read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "__all__" for t in node.targets):
            return list(ast.literal_eval(node.value))
        if isinstance(node, ast.ImportFrom) and node.level >= 1:
            names += [
                a.asname for a in node.names if a.asname and a.asname == a.name and not a.name.startswith("_")
            ]
    return names


@pytest.mark.parametrize("package", PACKAGES)
def test_reference_lists_every_reexport(package):
    listed = _hooks().public_names(package)
    expected = _reexports(package)
    assert expected, f"{package}: no re-exports found"
    assert set(listed) >= set(expected), (
        f"{package}: missing from the reference: {set(expected) - set(listed)}"
    )
    page = (
        ROOT / "docs" / "reference" / f"{package.removeprefix('jaxnav.') if '.' in package else package}.md"
    )
    assert f"<!-- api: {package} -->" in page.read_text()


def test_cli_reference_has_every_command():
    text = _hooks().cli_reference()
    from jaxnav.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    for name in sub.choices:
        assert re.search(rf"^## `jaxnav {name}`$", text, re.M), name
        assert f"usage: jaxnav {name}" in text
