"""mkdocs hooks of the jaxnav site (mkdocs.yml ``hooks``).

* The notebooks (``notebooks/*.ipynb``), ``CHANGELOG.md`` and ``benchmarks/README.md`` live
  outside ``docs/``; they are added to the site's files from where they are (nothing copied).
* ``<!-- api: MODULE -->`` in a page becomes one mkdocstrings block per public symbol of MODULE:
  the names the package re-exports (``from ._x import Y as Y``), without a leading underscore,
  not submodules. A symbol added to a package's ``__init__`` appears without editing the page.
* ``<!-- cli -->`` becomes the ``--help`` text of ``jaxnav`` and of each subcommand, rendered
  from ``jaxnav.cli.build_parser()`` at build time, so the page cannot go stale.
"""

from __future__ import annotations

import importlib
import io
import os
import re
import types
from contextlib import redirect_stdout
from pathlib import Path

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[1]
_API = re.compile(r"<!-- api: ([\w.]+) -->")


@event_priority(100)  # before mkdocs-jupyter's on_files, which picks up the notebooks
def on_files(files, config):
    site_dir = config["site_dir"]
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        files.append(File(f"notebooks/{nb.name}", str(ROOT), site_dir, config["use_directory_urls"]))
    for uri, path in (("changelog.md", "CHANGELOG.md"), ("benchmark-scripts.md", "benchmarks/README.md")):
        files.append(File.generated(config, uri, abs_src_path=str(ROOT / path)))
    return files


def public_names(module_name: str) -> list[str]:
    """The public symbols of a jaxnav package, in the order its ``__init__`` defines them."""
    module = importlib.import_module(module_name)
    return [
        name
        for name, value in vars(module).items()
        if not name.startswith("_") and not isinstance(value, types.ModuleType)
    ]


def _api_block(match: re.Match) -> str:
    module = match.group(1)
    return "\n\n".join(f"::: {module}.{name}" for name in public_names(module)) + "\n"


def cli_reference() -> str:
    """Markdown: ``jaxnav --help`` and ``jaxnav COMMAND --help`` for every subcommand."""
    os.environ["COLUMNS"] = "100"  # argparse wraps at $COLUMNS: a fixed width, the same every build
    from jaxnav.cli import build_parser

    parser = build_parser()
    parts = ["## `jaxnav`", "", "```text", parser.format_help().rstrip(), "```", ""]
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, command in sub.choices.items():
        buf = io.StringIO()
        with redirect_stdout(buf):
            command.print_help()
        parts += [f"## `jaxnav {name}`", "", "```text", buf.getvalue().rstrip(), "```", ""]
    return "\n".join(parts)


def on_page_markdown(markdown, page, config, files):
    markdown = _API.sub(_api_block, markdown)
    if "<!-- cli -->" in markdown:
        markdown = markdown.replace("<!-- cli -->", cli_reference())
    return markdown
