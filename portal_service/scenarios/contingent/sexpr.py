"""S-expressions: PDDL text as nested lists of lower-cased tokens, and back.

``parse("(at ?x)")`` is ``["at", "?x"]``; comments (``;`` to the end of the line) are dropped.
:func:`format_sexpr` writes a list back, one top-level item per line where it is long.
"""

from __future__ import annotations

from typing import Union

SExpr = Union[str, list["SExpr"]]


class SExprError(ValueError):
    """The text is not a balanced s-expression."""


def _tokens(text: str) -> list[str]:
    out: list[str] = []
    for line in text.splitlines():
        line = line.split(";", 1)[0]
        out.extend(line.replace("(", " ( ").replace(")", " ) ").split())
    return out


def parse(text: str) -> SExpr:
    """The one top-level expression of ``text`` (a PDDL file holds one ``(define ...)``)."""
    tokens = _tokens(text.lower())
    if not tokens:
        raise SExprError("the file is empty")
    stack: list[list[SExpr]] = [[]]
    for token in tokens:
        if token == "(":
            stack.append([])
        elif token == ")":
            if len(stack) == 1:
                raise SExprError("a ')' closes nothing")
            done = stack.pop()
            stack[-1].append(done)
        else:
            stack[-1].append(token)
    if len(stack) != 1:
        raise SExprError(f"{len(stack) - 1} '(' never closed")
    top = stack[0]
    if len(top) != 1:
        raise SExprError(f"expected one top-level expression, found {len(top)}")
    return top[0]


def format_sexpr(expr: SExpr, indent: int = 0, width: int = 100) -> str:
    """``expr`` as PDDL text: on one line if it fits in ``width`` (counting ``indent``), else its
    head on the first line (with the bound variables or condition of ``forall``, ``exists`` and
    ``when`` when they fit) and every other argument on a line of its own, indented by two."""
    if isinstance(expr, str):
        return expr
    flat = "(" + " ".join(format_sexpr(e, 0, 10**9) for e in expr) + ")"
    if indent + len(flat) <= width or not expr:
        return flat
    pad = " " * (indent + 2)
    head = expr[0] if isinstance(expr[0], str) else format_sexpr(expr[0], indent + 1, width)
    first, rest = "(" + head, list(expr[1:])
    if head in KEEP_FIRST and rest:
        lead = format_sexpr(rest[0], 0, 10**9)
        if indent + len(first) + 1 + len(lead) <= width:
            first += " " + lead
            rest = rest[1:]
    lines = [first]
    for item in rest:
        lines.append(pad + format_sexpr(item, indent + 2, width))
    return "\n".join(lines) + ")"


KEEP_FIRST = ("forall", "exists", "when")
