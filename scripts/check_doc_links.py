#!/usr/bin/env python3
"""Check that every link and image in README.md and docs/*.md resolves.

    python3 scripts/check_doc_links.py [FILE.md ...]

A relative link must name a file or folder of the checkout, and a `#heading` must be a heading of
the file it points into (GitHub's anchors: lower case, punctuation dropped, spaces as hyphens).
Web links are listed, not fetched. Exits 1 when anything is broken. Standard library only, so it
runs before any set-up.
"""
import re
import sys
import unicodedata
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# Pictures allowed to be missing for now (reported, not counted as broken): none since the ui-3.4
# suite's screenshots (docs/ui/) were committed.
PENDING = set()

FENCE = re.compile(r"^(```|~~~).*?^\1", re.M | re.S)
INLINE_CODE = re.compile(r"`[^`\n]*`")
HTML_COMMENT = re.compile(r"<!--.*?-->", re.S)
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
HTML_SRC = re.compile(r"<(?:img|a)\b[^>]*\b(?:src|href)=\"([^\"]+)\"", re.I)
HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$", re.M)


def prose(text):
    """The text without code and comments, where a link is only an example."""
    return INLINE_CODE.sub("", HTML_COMMENT.sub("", FENCE.sub("", text)))


def anchor(heading):
    """GitHub's anchor for a heading."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a linked heading keeps its words
    text = text.replace("`", "").strip().lower()
    kept = "".join(c for c in text
                   if c in " -_" or unicodedata.category(c)[0] in "LMN")
    return kept.replace(" ", "-")


def anchors(path):
    seen, result = {}, set()
    for heading in HEADING.findall(FENCE.sub("", path.read_text(encoding="utf-8"))):
        slug = anchor(heading)
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        result.add(slug if n == 0 else "{}-{}".format(slug, n))
    return result


def check(md):
    """(broken, pending, web) links of one Markdown file."""
    broken, pending, web = [], [], []
    text = prose(md.read_text(encoding="utf-8"))
    for target in LINK.findall(text) + HTML_SRC.findall(text):
        if re.match(r"[a-z][a-z0-9+.-]*:", target, re.I):
            web.append(target)
            continue
        path_part, _, fragment = target.partition("#")
        dest = (md.parent / path_part).resolve() if path_part else md
        shown = "{}: {}".format(md.relative_to(ROOT), target)
        try:
            relative = dest.relative_to(ROOT).as_posix()
        except ValueError:
            broken.append(shown + " (outside the checkout)")
            continue
        if not dest.exists():
            (pending if relative in PENDING else broken).append(shown)
        elif fragment and dest.suffix == ".md" and fragment not in anchors(dest):
            broken.append(shown + " (no such heading)")
    return broken, pending, web


def main(argv):
    files = [Path(a).resolve() for a in argv] or [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    broken, pending, web = [], [], []
    for md in files:
        b, p, w = check(md)
        broken += b
        pending += p
        web += w
    for target in sorted(set(web)):
        print("web link, not fetched: " + target)
    for link in pending:
        print("pending screenshot, not committed yet: " + link)
    for link in broken:
        print("BROKEN: " + link)
    print("{} files, {} broken, {} pending, {} web links".format(len(files), len(broken), len(pending), len(set(web))))
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
