"""MkDocs hooks of the documentation site (mkdocs.yml): the pages and files made at build time,
so that none of them can be stale.

- ``reference/cli.md``: every ``dqmr`` command's help, from the command's own argparse
  definition (:func:`dqmr.cli.parser`);
- ``benchmarks.md``: BENCHMARKS.md (which lives at the repository's root, next to the code it
  measures), its links into ``docs/`` made the site's, and the pages' links to it;
- ``figures/paper/*.png``: the paper's figures, its flights flown for them (native, ten
  seconds), which the getting-started page shows;
- ``tutorials/figures/*.png``: each tutorial's Python blocks run in order in a folder of its own
  (a failing block fails the build, naming the page and the block), and the figures they save
  under ``figures/`` are the ones the page shows;

and the docstrings' reST roles (``:func:``, ``:class:``, ...) dropped from the API pages.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import tempfile
from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parent.parent


def cli_reference() -> str:
    """The command line reference page: the top-level help, then each command's."""
    from dqmr import cli

    parser = cli.parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out = [
        "# Command line",
        "",
        "Generated from the command's own definition (`dqmr.cli.parser`) when the site is built.",
        "",
        "```text",
        parser.format_help().rstrip(),
        "```",
    ]
    for name, sub in commands.choices.items():
        out += ["", f"## `dqmr {name}`", "", "```text", sub.format_help().rstrip(), "```"]
    return "\n".join(out) + "\n"


def benchmarks_page() -> str:
    """BENCHMARKS.md with its links into docs/ as the site's."""
    text = (ROOT / "BENCHMARKS.md").read_text(encoding="utf-8")
    return re.sub(r"\]\(docs/", "](", text)


def paper_figures(folder: Path) -> list[Path]:
    """The paper's figures, flown and drawn into ``folder``."""
    import dqmr
    from dqmr import plots

    plots.headless()
    s = dqmr.Scenario.paper()
    flights = s.run()
    bound = plots.own_bound(flights, s)
    figures = {
        "fig2_paths": plots.fig2_paths(flights, s),
        "fig3_metrics": plots.fig3_metrics(flights, s, bound=bound),
        "phase_plane": plots.phase_plane(flights, s, bound=bound),
    }
    return [p for name, fig in figures.items() for p in plots.save(fig, folder, name) if p.suffix == ".png"]


def run_tutorial(page: Path, folder: Path) -> list[Path]:
    """The Python blocks of ``page`` run in order in ``folder``, in one namespace, what they
    print discarded; the PNG figures they saved under ``figures/``."""
    from dqmr import plots

    plots.headless()
    blocks = re.findall(r"^```python\n(.*?)^```", page.read_text(encoding="utf-8"), re.S | re.M)
    namespace: dict = {"__name__": "__tutorial__"}
    here = Path.cwd()
    os.chdir(folder)
    try:
        for i, code in enumerate(blocks, 1):
            try:
                with contextlib.redirect_stdout(io.StringIO()):
                    exec(compile(code, f"{page.name}, block {i}", "exec"), namespace)
            except Exception as err:
                raise RuntimeError(
                    f"docs/tutorials/{page.name}: block {i} of {len(blocks)} failed: {type(err).__name__}: {err}"
                ) from err
    finally:
        os.chdir(here)
    return sorted((folder / "figures").glob("*.png"))


def on_files(files, config):
    files.append(File.generated(config, "reference/cli.md", content=cli_reference()))
    files.append(File.generated(config, "benchmarks.md", content=benchmarks_page()))
    folder = Path(tempfile.mkdtemp(prefix="dqmr-docs-"))
    for png in paper_figures(folder):
        files.append(File.generated(config, f"figures/paper/{png.name}", abs_src_path=str(png)))
    for page in sorted((Path(config["docs_dir"]) / "tutorials").glob("*.md")):
        out = Path(tempfile.mkdtemp(prefix=f"dqmr-{page.stem}-"))
        for png in run_tutorial(page, out):
            files.append(File.generated(config, f"tutorials/figures/{png.name}", abs_src_path=str(png)))
    return files


def on_page_markdown(markdown, page, config, files):
    # The pages link BENCHMARKS.md where it lives, for reading them in the repository; the site
    # has it as a page of its own.
    return markdown.replace("](../BENCHMARKS.md", "](benchmarks.md")


#: A docstring's reST role before its code (``:func:`figure_size```), as Markdown renders it.
ROLE = re.compile(r":(?:func|class|mod|attr|meth|data|exc|obj):<code>~?")


def on_page_content(html, page, config, files):
    # The package's docstrings cross-reference in Sphinx's roles (for help() and IDEs, which show
    # them as written); the site shows the name alone.
    return ROLE.sub("<code>", html)
