"""The newcomer's door (issue 30): README.md stays short, links every docs page, and no relative
link in README.md, RESULTS.md or docs/ points at a missing file, nor at a heading (``#anchor``)
its page does not have (GitHub's anchors: the heading in lower case, punctuation dropped,
spaces as hyphens, ``-1``, ``-2`` for repeats)."""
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


#: [text](page.md#anchor), [text](#anchor): the target (maybe empty) and the anchor
ANCHORED = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s#>]*)#([^)\s>]+)>?\)")


def anchors(page: Path) -> set[str]:
    """The anchors GitHub gives the headings of ``page``."""
    text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.DOTALL)
    found, seen = set(), {}
    for heading in re.findall(r"^#{1,6}\s+(.*?)\s*#*\s*$", text, re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        found.add(slug if count == 0 else f"{slug}-{count}")
    return found


def anchor_problems(pages: list[Path], root: Path = ROOT) -> list[str]:
    problems = []
    for page in pages:
        text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.DOTALL)
        text = re.sub(r"`[^`\n]*`", "", text)
        for target, anchor in ANCHORED.findall(text):
            dest = page.parent / target if target else page
            if dest.suffix == ".md" and dest.is_file() and anchor not in anchors(dest):
                problems.append(f"{page.relative_to(root)}: {target}#{anchor}: no such heading")
    return problems


def test_every_anchor_names_a_heading_of_its_page():
    problems = anchor_problems([README, ROOT / "RESULTS.md", *doc_pages()])
    assert not problems, "\n".join(problems)


def test_anchors_are_githubs(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("# Title\n## The systems\n### Light model (`core/light/lighting.py`)\n"
                    "## Notes\n## Notes\n[a](#the-systems) [b](#light-model-corelightlightingpy) "
                    "[c](#notes-1) [d](#the-system)\n", encoding="utf-8")
    assert anchor_problems([page], tmp_path) == ["p.md: #the-system: no such heading"]
