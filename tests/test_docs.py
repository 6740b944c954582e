"""The documentation site (mkdocs.yml, `make docs`): built strictly from the repository (a
warning, a broken link or anchor fails it), every command and public name in its reference, the
figures it shows drawn by the build, and the pages opened in a real browser (headless Chromium,
Debian's package): title, navigation, an image, search; a screenshot kept in target/."""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

import dqmr
from dqmr import cli

ROOT = Path(__file__).resolve().parent.parent
mkdocs = pytest.importorskip("mkdocs", reason="mkdocs (the docs extra) is not installed")


def _build(out: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert done.returncode == 0, done.stderr[-3000:]


def test_a_broken_link_fails_the_build(tmp_path):
    # What "strict" buys, on a site of one page that links nowhere. (Not with -q: mkdocs counts
    # the warnings it logs, and -q logs none, so a quiet strict build passes anything.)
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "index.md").write_text("# x\n\n[nowhere](missing.md)\n")
    (tmp_path / "mkdocs.yml").write_text("site_name: x\nstrict: true\nvalidation:\n  links:\n    not_found: warn\n")
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build"], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode != 0 and "missing.md" in done.stderr


@pytest.mark.slow
def test_the_site_builds_with_every_command_and_name_and_renders_in_a_browser(tmp_path):
    # One build (15 s: it flies the paper for its figure and runs the tutorials), every check on it.
    site = tmp_path / "site"
    _build(site)
    _cli_reference_has_every_command(site)
    _python_reference_has_every_public_name(site)
    _getting_started_figure_is_the_builds(site)
    _tutorials_show_the_figures_they_drew(site)
    _c_tutorial_shows_the_tested_program(site)
    _renders_in_a_browser(site)


def _cli_reference_has_every_command(site: Path) -> None:
    """Every command and option, as the parser defines them."""
    page = (site / "reference" / "cli.html").read_text(encoding="utf-8")
    parser = cli.parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    assert len(commands) >= 10
    for name, sub in commands.items():
        assert f"dqmr {name}" in page, name
        for action in sub._actions:
            for option in action.option_strings:
                assert option in page, (name, option)


def _python_reference_has_every_public_name(site: Path) -> None:
    page = (site / "reference" / "python.html").read_text(encoding="utf-8")
    modules = {"logs", "provenance", "schema"}
    missing = [n for n in dqmr.__all__ if n not in modules and not re.search(rf'id="[\w.]*\b{re.escape(n)}"', page)]
    assert missing == [], missing
    assert ":func:" not in page and ":class:" not in page, "a docstring's reST role shows as written"


def _tutorials_show_the_figures_they_drew(site: Path) -> None:
    """Every image a tutorial page shows is a PNG in the site (drawn by running the page)."""
    pages = sorted((site / "tutorials").glob("*.html"))
    assert len(pages) >= 4
    shown = [src for page in pages for src in re.findall(r'<img[^>]*src="([^"]+)"', page.read_text(encoding="utf-8"))]
    assert len(shown) >= 3, shown
    for src in shown:
        assert (site / "tutorials" / src).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", src


def _c_tutorial_shows_the_tested_program(site: Path) -> None:
    """The C tutorial's code is included from the program `make test` compiles and runs."""
    import html

    page = html.unescape(re.sub(r"<[^>]+>", "", (site / "tutorials" / "c-controller.html").read_text(encoding="utf-8")))
    program = (ROOT / "crates" / "dqmr-ffi" / "c" / "paper_flight.c").read_text(encoding="utf-8")
    for section in ("create", "closed-loop"):
        body = re.search(rf"--8<-- \[start:{section}\] \*/\n(.*?)\n\s*/\* --8<-- \[end:{section}\]", program, re.S).group(1)
        lines = [line.strip() for line in body.splitlines() if line.strip()]
        assert lines and all(line in page for line in lines), section


def test_a_tutorial_block_that_fails_fails_the_build_naming_it(tmp_path):
    sys.path.insert(0, str(ROOT / "tools"))
    try:
        import docs_hooks
    finally:
        sys.path.pop(0)
    page = tmp_path / "broken.md"
    page.write_text("# x\n\n```python\nx = 1\n```\n\n```python\nraise ValueError('no such vehicle')\n```\n")
    with pytest.raises(RuntimeError, match=r"broken.md: block 2 of 2 failed: ValueError: no such vehicle"):
        docs_hooks.run_tutorial(page, tmp_path)


def _getting_started_figure_is_the_builds(site: Path) -> None:
    index = (site / "index.html").read_text(encoding="utf-8")
    assert 'src="figures/paper/fig3_metrics.png"' in index
    png = (site / "figures" / "paper" / "fig3_metrics.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def _pages(nav) -> list[str]:
    """The page files of a mkdocs nav, in order."""
    if isinstance(nav, str):
        return [nav]
    if isinstance(nav, dict):
        return [p for v in nav.values() for p in _pages(v)]
    return [p for item in nav for p in _pages(item)]


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def _renders_in_a_browser(site: Path) -> None:
    """Title, navigation (every page of mkdocs.yml's nav), the figure loaded, search answering;
    screenshots in target/. CI installs Debian's chromium (make browser); elsewhere it is
    skipped, saying why."""
    browser = _chromium()
    if browser is None:
        if os.environ.get("CI"):
            pytest.fail("CI without chromium: `make browser` installs it")
        pytest.skip("no chromium here (Debian's package: `make browser`)")
    playwright = pytest.importorskip("playwright.sync_api")
    server = subprocess.Popen(
        [sys.executable, "-m", "http.server", "0", "--bind", "127.0.0.1", "-d", str(site)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        port = int(re.search(r"port (\d+)", server.stdout.readline()).group(1))
        with playwright.sync_playwright() as p:
            b = p.chromium.launch(executable_path=browser, args=["--no-sandbox"])
            page = b.new_page(viewport={"width": 1280, "height": 900})
            page.goto(f"http://127.0.0.1:{port}/index.html")
            assert page.title().startswith("dqmr")
            nav = page.locator("nav.md-nav--primary a.md-nav__link[href$='.html']")
            assert nav.count() == len(_pages(yaml.safe_load((ROOT / "mkdocs.yml").read_text())["nav"])), nav.count()
            figure = page.locator("img[src='figures/paper/fig3_metrics.png']")
            assert figure.evaluate("img => img.complete && img.naturalWidth") > 500
            (ROOT / "target").mkdir(exist_ok=True)
            page.screenshot(path=str(ROOT / "target" / "docs-index.png"))
            page.goto(f"http://127.0.0.1:{port}/index.html?q=maneuver%20regulation")
            page.wait_for_selector(".md-search-result__item", timeout=15_000)
            assert page.locator(".md-search-result__item").count() > 3
            page.screenshot(path=str(ROOT / "target" / "docs-search.png"))
            b.close()
    finally:
        server.terminate()


def test_every_public_name_has_its_documentation():
    # What the reference renders: each public class and function of `import dqmr` with its
    # docstring, every public member of its classes too, and the constants theirs (the stub's).
    import inspect

    import griffe

    stub = griffe.load("dqmr._core", search_paths=[str(ROOT / "python")], allow_inspection=False)
    missing = []
    for name in dqmr.__all__:
        obj = getattr(dqmr, name)
        if inspect.ismodule(obj):
            continue
        if isinstance(obj, (int, float, str, list, tuple, dict)):
            if name in stub.members and not stub[name].docstring:
                missing.append(name)
            continue
        if not inspect.getdoc(obj):
            missing.append(name)
        if inspect.isclass(obj):
            members = {m: v for m, v in vars(obj).items() if not m.startswith("_") and (callable(v) or hasattr(v, "__get__"))}
            missing += [f"{name}.{m}" for m, v in members.items() if not getattr(v, "__doc__", None)]
    assert missing == [], missing
