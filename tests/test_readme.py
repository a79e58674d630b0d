"""The README and the docs stay current: every config key documented in docs/config.md, that
table as the generator prints it, the README short, its docs links alive, and CI runs the
README's commands."""

import re
from pathlib import Path

from yoyo.config import describe_keys
from yoyo.tools.cli.cmd_config import markdown_table

ROOT = Path(__file__).resolve().parents[1]
CONFIG_DOC = ROOT / "docs" / "config.md"
README_MAX_LINES = 250


def config_doc_table() -> str:
    """The markdown table of docs/config.md: its lines from the header row to the table's end."""
    lines = CONFIG_DOC.read_text().splitlines()
    start = lines.index(markdown_table().splitlines()[0])
    end = start
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    return "\n".join(lines[start:end])


def test_every_config_key_is_in_the_config_doc():
    text = CONFIG_DOC.read_text()
    missing = [key for key, _, _ in describe_keys() if f"`{key}`" not in text]
    assert not missing, f"docs/config.md lacks config keys: {missing} (regenerate it: yoyo config --markdown)"


def test_config_doc_is_what_the_generator_prints():
    assert config_doc_table() == markdown_table(), \
        "docs/config.md differs from `yoyo config --markdown`: regenerate its table"


def test_ci_runs_the_readme_commands():
    readme = (ROOT / "README.md").read_text().splitlines()
    block = readme[readme.index("```bash") + 1:readme.index("```bash") + 3]
    setup = {re.split(r"\s+&&\s+", line)[0].strip() for line in block}
    tests = re.split(r"\s+&&\s+", block[1])[1].split("#")[0].strip()
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert len(setup) == 1 and next(iter(setup)) in ci
    assert tests in ci


def test_readme_is_short():
    n = len((ROOT / "README.md").read_text().splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines (at most {README_MAX_LINES}; the rest: docs/)"


def test_readme_docs_links_resolve():
    text = (ROOT / "README.md").read_text()
    links = re.findall(r"\]\(((?:docs/|CHANGELOG)[^)#\s]*)", text)
    assert links, "the README links no docs page"
    dead = sorted({link for link in links if not (ROOT / link).is_file()})
    assert not dead, f"README links to missing files: {dead}"


def test_docs_pages_links_resolve():
    """Relative links between the docs pages (and to their pictures) point at files."""
    dead = []
    for page in sorted((ROOT / "docs").glob("*.md")):
        for link in re.findall(r"\]\(([^)#\s:]+)(?:#[^)]*)?\)", page.read_text()):
            if not (page.parent / link).is_file():
                dead.append(f"{page.name}: {link}")
    assert not dead, f"dead links in docs/: {dead}"
