"""The newcomer's door (issue 30): README.md stays short, links every docs page, and no relative
link in README.md or docs/ points at a missing file (anchors are not checked)."""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
DOCS = ROOT / "docs"
#: [text](target) and ![alt](target), the target up to a space, ')' or '#'
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s#>]*)[^)]*\)")
EXTERNAL = re.compile(r"^[a-z][a-z0-9+.-]*:", re.IGNORECASE)   # http:, https:, mailto:, ...


def links_in(text: str) -> list[str]:
    """Relative link targets of markdown ``text``; code blocks and code spans are not links."""
    text = re.sub(r"```.*?```", "", text, flags=re.DOTALL)
    text = re.sub(r"`[^`\n]*`", "", text)
    return [t for t in LINK.findall(text) if t and not EXTERNAL.match(t)]


def relative_links(page: Path) -> list[str]:
    return links_in(page.read_text(encoding="utf-8"))


def doc_pages() -> list[Path]:
    return sorted(DOCS.rglob("*.md"))


def test_readme_is_short():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 150, f"README.md has {len(lines)} lines, at most 150"


def test_every_docs_page_is_linked_from_the_readme():
    linked = {(ROOT / t).resolve() for t in relative_links(README)}
    missing = [str(p.relative_to(ROOT)) for p in doc_pages() if p.resolve() not in linked]
    assert not missing, f"docs pages not linked from README.md: {missing}"


def test_every_relative_link_resolves():
    broken = [f"{page.relative_to(ROOT)}: {target}"
              for page in [README, *doc_pages()]
              for target in relative_links(page)
              if not (page.parent / target).exists()]
    assert not broken, "links to missing files:\n" + "\n".join(broken)


def test_links_in_reads_images_and_anchored_links_not_code_or_urls():
    text = ("[a](x.md#part) ![b](images/y.svg) [c](https://e.org) [d](#here)"
            " `[e](code.md)`\n```\n[f](block.md)\n```\n")
    assert links_in(text) == ["x.md", "images/y.svg"]
