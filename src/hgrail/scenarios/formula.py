"""Precondition formulas of a scenario (SPEC §4): ``and``, ``or``, ``not``, parentheses, ``true``.

A formula is parsed once into a small tree of tuples and evaluated against the set of goals that
currently hold. Precedence, lowest first: ``or``, ``and``, ``not``.

Examples
--------
>>> f = parse("G4 and not (G1 or G2)")
>>> evaluate(f, {"G4"}), evaluate(f, {"G4", "G2"})
(True, False)
>>> sorted(names(f))
['G1', 'G2', 'G4']
"""

from __future__ import annotations

import re
from collections.abc import Container

__all__ = ["Formula", "FormulaError", "TRUE", "parse", "evaluate", "names"]

# A formula tree: a goal name, True, ("not", f), ("and", f, g) or ("or", f, g).
Formula = str | bool | tuple
TRUE: Formula = True

_TOKEN = re.compile(r"\s*(\(|\)|[A-Za-z_][A-Za-z0-9_\-]*)")
_KEYWORDS = {"and", "or", "not", "true"}


class FormulaError(ValueError):
    """A precondition formula that does not parse."""


def _tokenize(text: str) -> list[str]:
    tokens, pos = [], 0
    text = text.rstrip()
    while pos < len(text):
        match = _TOKEN.match(text, pos)
        if match is None:
            raise FormulaError(f"unexpected character {text[pos:].strip()[0]!r} in {text!r}")
        tokens.append(match.group(1))
        pos = match.end()
    return tokens


def parse(text: str) -> Formula:
    """Parse ``text`` into a formula tree; raise :class:`FormulaError` when it is malformed."""
    tokens = _tokenize(text)
    if not tokens:
        raise FormulaError("empty formula (write 'true' for no precondition)")
    tree, rest = _parse_or(tokens)
    if rest:
        raise FormulaError(f"unexpected {rest[0]!r} in {text!r}")
    return tree


def _parse_or(tokens: list[str]) -> tuple[Formula, list[str]]:
    left, tokens = _parse_and(tokens)
    while tokens and tokens[0] == "or":
        right, tokens = _parse_and(tokens[1:])
        left = ("or", left, right)
    return left, tokens


def _parse_and(tokens: list[str]) -> tuple[Formula, list[str]]:
    left, tokens = _parse_not(tokens)
    while tokens and tokens[0] == "and":
        right, tokens = _parse_not(tokens[1:])
        left = ("and", left, right)
    return left, tokens


def _parse_not(tokens: list[str]) -> tuple[Formula, list[str]]:
    if not tokens:
        raise FormulaError("formula ends where a goal name was expected")
    head, rest = tokens[0], tokens[1:]
    if head == "not":
        inner, rest = _parse_not(rest)
        return ("not", inner), rest
    if head == "(":
        inner, rest = _parse_or(rest)
        if not rest or rest[0] != ")":
            raise FormulaError("missing ')'")
        return inner, rest[1:]
    if head == "true":
        return True, rest
    if head in _KEYWORDS or head == ")":
        raise FormulaError(f"expected a goal name, got {head!r}")
    return head, rest


def evaluate(formula: Formula, holding: Container[str]) -> bool:
    """Truth of ``formula`` when exactly the goals in ``holding`` hold."""
    if formula is True:
        return True
    if isinstance(formula, str):
        return formula in holding
    op = formula[0]
    if op == "not":
        return not evaluate(formula[1], holding)
    if op == "and":
        return evaluate(formula[1], holding) and evaluate(formula[2], holding)
    return evaluate(formula[1], holding) or evaluate(formula[2], holding)


def names(formula: Formula) -> set[str]:
    """The goal names a formula mentions."""
    if formula is True:
        return set()
    if isinstance(formula, str):
        return {formula}
    return set().union(*(names(part) for part in formula[1:]))
