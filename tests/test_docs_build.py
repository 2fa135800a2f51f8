"""The manual in docs/ builds as a site with ``mkdocs build --strict``, and the README's links resolve.

A warning fails the build: a broken link or anchor, a page left out of the nav, an API object that
mkdocstrings cannot resolve, a docstring griffe cannot parse. Without mkdocs (the ``docs`` extra)
the build tests skip with the reason, except under CI (``CI=1``), where they fail. README.md is not
part of the site: its relative links are checked here against the files of the checkout.
"""

import importlib.util
import re
import subprocess
import sys

import pytest

from helpers import IN_CI, ROOT


def need_mkdocs():
    """Skip (under CI: fail) unless mkdocs and mkdocstrings' Python handler are installed."""
    missing = [package for package, module in (("mkdocs", "mkdocs"), ("mkdocstrings-python", "mkdocstrings_handlers"))
               if importlib.util.find_spec(module) is None]
    if missing:
        reason = f"needs {', '.join(missing)} (pip install '.[docs]')"
        if IN_CI:
            pytest.fail(f"CI: {reason}")
        pytest.skip(reason)


def build(config, site):
    """``mkdocs build --strict`` of ``config`` into ``site``: (exit code, the lines of its log that warn)."""
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file", str(config),
                           "--site-dir", str(site)], capture_output=True, text=True, timeout=600, cwd=config.parent)
    log = done.stdout + done.stderr
    return done.returncode, [line for line in log.splitlines() if line.startswith(("WARNING", "ERROR"))]


def test_the_site_builds_without_a_warning(tmp_path):
    need_mkdocs()
    code, warnings = build(ROOT / "mkdocs.yml", tmp_path / "site")
    assert warnings == [] and code == 0
    assert (tmp_path / "site" / "index.html").is_file()
    api = (tmp_path / "site" / "api" / "core.lqg" / "index.html").read_text()
    assert "design_lqg" in api  # the API page holds the module's functions, from their docstrings


def test_the_strict_build_fails_on_a_broken_link(tmp_path):
    """The same validation settings on a two-page site whose link names a missing page: the build fails."""
    need_mkdocs()
    import yaml

    ours = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "index.md").write_text("# Home\n\nSee [the other page](other.md) and [a missing one](gone.md).\n")
    (tmp_path / "docs" / "other.md").write_text("# Other\n")
    config = tmp_path / "mkdocs.yml"
    config.write_text(yaml.safe_dump({"site_name": "t", "docs_dir": "docs", "validation": ours["validation"],
                                      "nav": ["index.md", "other.md"]}))
    code, warnings = build(config, tmp_path / "site")
    assert code != 0 and any("gone.md" in line for line in warnings), warnings


#: A Markdown link or image: [text](target) or ![alt](target), the target up to a space or the closing parenthesis.
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def relative_links(text):
    """The relative targets of the Markdown links in ``text`` outside code (no scheme, no bare anchor)."""
    prose = re.sub(r"```.*?```", "", text, flags=re.DOTALL)
    prose = re.sub(r"`[^`\n]*`", "", prose)
    return [t for t in LINK.findall(prose) if not re.match(r"^[a-z][a-z0-9+.-]*:", t) and not t.startswith("#")]


def test_relative_links_are_found_outside_code():
    text = "[a](docs/a.md) ![b](img/b.png \"t\") [c](https://x.org) [d](#top) `[e](no.md)`\n```\n[f](no.md)\n```\n"
    assert relative_links(text) == ["docs/a.md", "img/b.png"]


def test_every_relative_link_in_the_readme_resolves():
    readme = ROOT / "README.md"
    links = relative_links(readme.read_text())
    assert links, "the README links into docs/"
    missing = [t for t in links if not (readme.parent / t.split("#")[0]).exists()]
    assert missing == []
