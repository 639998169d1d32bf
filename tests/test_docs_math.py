"""The LaTeX of docs/theory.md: well formed, every numbered equation of the paper kept once.

docs/theory.md writes its mathematics for pymdownx.arithmatex (generic mode): `$...$` inline and
`$$...$$` displayed, with the paper's numbers as `\\tag{N}`. These tests read the page's source
(no build): each formula's braces and environments balance, no dollar is left unpaired, each
equation number the ASCII version of the page had ((1)-(47), with (35a)-(35c), and P1-P4, Ass. 4)
is tagged exactly once and in the paper's order, and the Markdown conversion hands every formula
to MathJax unchanged (no emphasis or escape eats an underscore, an asterisk or a backslash).
"""

import html
import re
from pathlib import Path

import pytest

THEORY = Path(__file__).resolve().parents[1] / "docs" / "theory.md"

# The equation numbers of the ASCII page (the lines "(N) ..." of its code blocks, in that order),
# then the labels it gave the model's properties and Assumption 4.
PAPER_TAGS = [str(n) for n in range(1, 35)] + ["35a", "35b", "35c"]
PAPER_TAGS += [str(n) for n in range(36, 48)]
OTHER_TAGS = ["P1", "P2", "P3", "P4", "Ass. 4"]

FENCE = re.compile(r"^[ \t]*```.*?^[ \t]*```[ \t]*$", re.S | re.M)
CODE_SPAN = re.compile(r"(`+)(?:(?!\1).)+?\1", re.S)
DISPLAY = re.compile(r"\$\$(.+?)\$\$", re.S)
# arithmatex's "smart dollar": no space after the opening $ nor before the closing one
INLINE = re.compile(r"(?<![\\$])\$(?![\s$])((?:\\.|[^\\$])+?)(?<!\s)\$")
TAG = re.compile(r"\\tag\{([^{}]*)\}")


def _source() -> str:
    """The page without its code (fenced blocks and code spans hold no math)."""
    text = THEORY.read_text(encoding="utf-8")
    text = FENCE.sub("", text)
    return CODE_SPAN.sub("", text)


def _formulas() -> tuple[list[str], list[str], str]:
    """(displayed, inline, the text with both taken out), in page order."""
    text = _source()
    displayed = [m.group(1) for m in DISPLAY.finditer(text)]
    text = DISPLAY.sub(" ", text)
    inline = [m.group(1) for m in INLINE.finditer(text)]
    return displayed, inline, INLINE.sub(" ", text)


def _balance_errors(tex: str) -> list[str]:
    """What does not balance in one formula: braces, \\left/\\right, \\begin/\\end, norms."""
    errors = []
    unescaped = re.sub(r"\\[{}]", "", re.sub(r"\\\\", "", tex))
    depth = 0
    for char in unescaped:
        depth += {"{": 1, "}": -1}.get(char, 0)
        if depth < 0:
            errors.append("a } closes no {")
            break
    if depth > 0:
        errors.append(f"{depth} unclosed {{")
    if len(re.findall(r"\\left\b", tex)) != len(re.findall(r"\\right\b", tex)):
        errors.append("\\left and \\right differ in number")
    stack = []
    for kind, env in re.findall(r"\\(begin|end)\{([^}]*)\}", tex):
        if kind == "begin":
            stack.append(env)
        elif not stack or stack.pop() != env:
            errors.append(f"\\end{{{env}}} closes no \\begin{{{env}}}")
    errors += [f"\\begin{{{env}}} is not closed" for env in stack]
    if len(re.findall(r"\\\|", tex)) % 2:
        errors.append("an odd number of \\| (a norm not closed)")
    if tex.count(r"\lVert") != tex.count(r"\rVert"):
        errors.append("\\lVert and \\rVert differ in number")
    return errors


def _squash(tex: str) -> str:
    return " ".join(tex.split())


def test_the_page_has_math_for_arithmatex():
    displayed, inline, rest = _formulas()
    assert len(displayed) >= 20 and len(inline) >= 500
    # what is left is prose: no dollar without its pair, no raw \( \[ MathJax would not see
    assert "$" not in rest
    assert not re.search(r"\\[(\[]", rest)


def test_every_formula_balances():
    displayed, inline, _ = _formulas()
    bad = {tex.strip()[:80]: err for tex in displayed + inline if (err := _balance_errors(tex))}
    assert not bad


def test_each_equation_of_the_paper_is_tagged_once_and_in_order():
    displayed, inline, _ = _formulas()
    assert not [tex for tex in inline if r"\tag" in tex], "a \\tag belongs in displayed math"
    tags = [tag for tex in displayed for tag in TAG.findall(tex)]
    missing = [t for t in PAPER_TAGS + OTHER_TAGS if tags.count(t) == 0]
    repeated = sorted({t for t in tags if tags.count(t) > 1})
    unknown = sorted(set(tags) - set(PAPER_TAGS + OTHER_TAGS))
    assert (missing, repeated, unknown) == ([], [], [])
    assert [t for t in tags if t in PAPER_TAGS] == PAPER_TAGS


def test_markdown_hands_every_formula_to_mathjax_unchanged():
    markdown = pytest.importorskip("markdown")
    pytest.importorskip("pymdownx.arithmatex")
    page = markdown.markdown(
        THEORY.read_text(encoding="utf-8"),
        extensions=["admonition", "attr_list", "tables", "toc", "pymdownx.arithmatex",
                    "pymdownx.highlight", "pymdownx.superfences"],
        extension_configs={"pymdownx.arithmatex": {"generic": True}},
    )  # fmt: skip
    wrapped = r'<(div|span) class="arithmatex">(?:\\\[(.*?)\\\]|\\\((.*?)\\\))</\1>'
    rendered = [
        html.unescape(m.group(2) if m.group(1) == "div" else m.group(3))
        for m in re.finditer(wrapped, page, re.S)
    ]
    # the same formulas in page order, whitespace aside (a list item's indentation is dropped)
    text = _source()
    source = [
        m.group(1) or m.group(2)
        for m in re.finditer(r"\$\$(.+?)\$\$|" + INLINE.pattern, text, re.S)
    ]
    assert [_squash(t) for t in rendered] == [_squash(t) for t in source]
