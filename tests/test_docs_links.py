"""Every relative link in README.md and docs/ resolves: the file exists and, with a ``#anchor``,
the target Markdown file has a heading of that anchor (GitHub's slugs)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
#: ``[text](target)``, the target without spaces; images (``![...](...)``) included.
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^(```|~~~).*?^\1", re.MULTILINE | re.DOTALL)
INLINE_CODE = re.compile(r"`[^`\n]*`")


def slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading: lower case, punctuation but ``-`` and ``_`` dropped,
    spaces to ``-``."""
    text = re.sub(r"[`*]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every heading anchor of a Markdown file (repeated headings get ``-1``, ``-2``, ...)."""
    seen: dict[str, int] = {}
    out = set()
    for line in FENCE.sub("", path.read_text()).splitlines():
        m = re.match(r"#{1,6}\s+(.*)", line)
        if m:
            base = slug(m.group(1))
            n = seen.get(base, 0)
            seen[base] = n + 1
            out.add(base if n == 0 else f"{base}-{n}")
    return out


def links(path: Path) -> list[str]:
    """The link targets of a Markdown file, outside code blocks and inline code."""
    text = INLINE_CODE.sub("", FENCE.sub("", path.read_text()))
    return LINK.findall(text)


def broken(path: Path) -> list[str]:
    bad = []
    for target in links(path):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto: ...
            continue
        file_part, _, anchor = target.partition("#")
        dest = (path.parent / file_part).resolve() if file_part else path
        if not dest.exists():
            bad.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"{target}: no heading #{anchor} in {dest.name}")
    return bad


def test_the_checker_finds_what_is_broken(tmp_path):
    (tmp_path / "a.md").write_text("# Top\n## The oracle: what T* is\n")
    doc = tmp_path / "b.md"
    doc.write_text("[ok](a.md#the-oracle-what-t-is) [self](#here) [web](https://x.org/y)\n"
                   "# Here\n`[code](nothere.md)`\n```\n[block](nothere.md)\n```\n"
                   "[gone](missing.md) [wrong](a.md#nowhere)\n")
    assert broken(doc) == ["missing.md: no such file", "a.md#nowhere: no heading #nowhere in a.md"]


def test_every_relative_link_resolves():
    assert len(DOCS) >= 10
    bad = {str(p.relative_to(ROOT)): b for p in DOCS if (b := broken(p))}
    assert not bad, f"broken links: {bad}"
