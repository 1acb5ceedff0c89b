"""Parse infix text into a :class:`Program`, without ``eval``.

Grammar (left-associative, ``*`` and ``/`` bind tighter than ``+`` and ``-``)::

    expr    := term (("+" | "-") term)*
    term    := unary (("*" | "/") unary)*
    unary   := "-" NUMBER | "-" unary | "+" unary | primary
    primary := NUMBER | NAME "(" expr ("," expr)* ")" | NAME | "(" expr ")"

A minus directly before a number is a negative constant; before anything else it is ``neg``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

from .primitives import BUILTIN_PRIMITIVES, FunctionSet
from .program import CONSTANT, Program, feature_code

__all__ = ["ExpressionSyntaxError", "parse"]

# Digits are ASCII ones ([0-9], not \d, which takes "x\u0663" for x3); names may hold other
# letters, as expression names keep them.
_TOKEN = re.compile(
    r"\s*(?:(?P<number>(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)"
    r"|(?P<name>[A-Za-z_]\w*)|(?P<op>[-+*/(),]))"
)
_BINARY = {"+": "add", "-": "sub", "*": "mul", "/": "div"}
_DEFAULT_NAME = re.compile(r"x([0-9]+)\Z")
# Far more inputs than any GP search uses; the bound keeps codes (int32) and default name lists
# (printing builds x0 .. x<max>) small for hostile text such as "x99999999999".
_MAX_FEATURE_INDEX = 999_999


class ExpressionSyntaxError(ValueError):
    """Raised for text that is not a valid expression; the message points at the problem."""


def _tokenize(text: str) -> list[tuple[str, str, int]]:
    tokens, position = [], 0
    stripped_end = len(text.rstrip())
    while position < stripped_end:
        match = _TOKEN.match(text, position)
        if match is None or match.end() == position:
            bad = text[position:].lstrip()[:1]
            column = len(text) - len(text[position:].lstrip())
            raise ExpressionSyntaxError(
                f"Unexpected character {bad!r} at position {column} in {text!r}."
            )
        kind = match.lastgroup
        tokens.append((kind, match.group(kind), match.start(kind)))
        position = match.end()
    tokens.append(("end", "", len(text)))
    return tokens


class _Parser:
    def __init__(self, text: str, feature_names, function_set: FunctionSet):
        self.text = text
        self.tokens = _tokenize(text)
        self.index = 0
        self.function_set = function_set
        self.feature_index = (
            None if feature_names is None else {name: i for i, name in enumerate(feature_names)}
        )
        self.codes: list[int] = []
        self.constants: list[float] = []

    # Nodes are built as nested lists [code, constant, children] and flattened at the end, because
    # infix order is not prefix order (the operator comes after its left operand).
    def peek(self) -> tuple[str, str, int]:
        return self.tokens[self.index]

    def take(self) -> tuple[str, str, int]:
        token = self.tokens[self.index]
        self.index += 1
        return token

    def fail(self, message: str, token=None) -> ExpressionSyntaxError:
        token = token or self.peek()
        where = "end of text" if token[0] == "end" else f"{token[1]!r} at position {token[2]}"
        return ExpressionSyntaxError(f"{message} (at {where} in {self.text!r}).")

    def expect(self, value: str) -> None:
        token = self.take()
        if token[1] != value or token[0] != "op":
            raise self.fail(f"Expected {value!r}", token)

    def function_code(self, name: str, token) -> int:
        try:
            return self.function_set.code(name)
        except KeyError:
            raise self.fail(
                f"Function {name!r} is not in the function set {list(self.function_set.names)}",
                token,
            ) from None

    def expression(self):
        node = self.term()
        while self.peek()[0] == "op" and self.peek()[1] in "+-":
            token = self.take()
            node = [self.function_code(_BINARY[token[1]], token), 0.0, [node, self.term()]]
        return node

    def term(self):
        node = self.unary()
        while self.peek()[0] == "op" and self.peek()[1] in "*/":
            token = self.take()
            node = [self.function_code(_BINARY[token[1]], token), 0.0, [node, self.unary()]]
        return node

    def unary(self):
        token = self.peek()
        if token[0] == "op" and token[1] == "-":
            self.take()
            if self.peek()[0] == "number":
                return [CONSTANT, -self.number(self.take()), []]
            return [self.function_code("neg", token), 0.0, [self.unary()]]
        if token[0] == "op" and token[1] == "+":
            self.take()
            return self.unary()
        return self.primary()

    def primary(self):
        token = self.take()
        kind, value = token[0], token[1]
        if kind == "number":
            return [CONSTANT, self.number(token), []]
        if kind == "op" and value == "(":
            node = self.expression()
            self.expect(")")
            return node
        if kind == "name":
            if self.peek()[1] == "(" and self.peek()[0] == "op":
                return self.call(token)
            return [feature_code(self.feature(token)), 0.0, []]
        raise self.fail("Expected a number, a name or '('", token)

    def call(self, name_token):
        code = self.function_code(name_token[1], name_token)
        self.expect("(")
        args = [self.expression()]
        while self.peek()[1] == "," and self.peek()[0] == "op":
            self.take()
            args.append(self.expression())
        self.expect(")")
        arity = self.function_set[code].arity
        if len(args) != arity:
            raise self.fail(
                f"Function {name_token[1]!r} takes {arity} argument(s), got {len(args)}",
                name_token,
            )
        return [code, 0.0, args]

    def number(self, token) -> float:
        value = float(token[1])
        if not math.isfinite(value):
            raise self.fail("Number out of the floating-point range", token)
        return value

    def feature(self, token) -> int:
        name = token[1]
        if self.feature_index is not None:
            if name in self.feature_index:
                return self.feature_index[name]
            raise self.fail(
                f"Unknown feature {name!r}; features are {list(self.feature_index)}", token
            )
        match = _DEFAULT_NAME.match(name)
        if match is None:
            raise self.fail(f"Unknown feature {name!r}; without feature names use x0, x1, ...",
                            token)
        index = int(match.group(1))
        if index > _MAX_FEATURE_INDEX:
            raise self.fail(f"Feature index {index} is too large", token)
        return index

    def parse(self) -> Program:
        if self.peek()[0] == "end":
            raise ExpressionSyntaxError("Cannot parse an empty expression.")
        root = self.expression()
        if self.peek()[0] != "end":
            raise self.fail("Unexpected text after a complete expression")
        stack = [root]
        while stack:
            code, constant, children = stack.pop()
            self.codes.append(code)
            self.constants.append(constant)
            stack.extend(reversed(children))
        return Program(self.codes, self.constants, self.function_set)


def parse(
    text: str,
    feature_names: Sequence[str] | None = None,
    function_set: FunctionSet | None = None,
) -> Program:
    """Parse infix text into a program.

    Parameters
    ----------
    text : str
        E.g. ``"0.5*x0 + tanh(x1 - 2)"``.
    feature_names : sequence of str, optional
        Names of the inputs, in order. Without it, inputs are written ``x0, x1, ...``.
    function_set : FunctionSet, optional
        The primitives the program may use; default all built-in primitives.

    Returns
    -------
    Program

    Raises
    ------
    ExpressionSyntaxError
        For text that is not an expression, naming the offending token and its position.

    Examples
    --------
    >>> str(parse("x0 * x1 + tanh(x2)"))
    'x0 * x1 + tanh(x2)'
    >>> parse("x0 +* 2")
    Traceback (most recent call last):
    ...
    skgp_ehsi.gp.parse.ExpressionSyntaxError: Expected a number, a name or '(' (at '*' at position 4 in 'x0 +* 2').
    """  # noqa: E501
    if not isinstance(text, str):
        raise TypeError(f"Expression must be a string, got {type(text).__name__}.")
    if function_set is None:
        function_set = FunctionSet(tuple(BUILTIN_PRIMITIVES.values()))
    try:
        return _Parser(text, feature_names, function_set).parse()
    except RecursionError:
        # The descent recurses per level of brackets, calls and unary signs.
        raise ExpressionSyntaxError(
            f"Expression nested too deeply to parse ({len(text)} characters)."
        ) from None
