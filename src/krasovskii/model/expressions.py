"""A whitelist parser for the expressions found in system files.

Expressions are *data, never code*.  ``sympy.sympify`` and ``parse_expr`` call
Python's ``eval`` on their input, so a system file entry such as
``__import__('os').system('...')`` would run.  Here the text is parsed with
:mod:`ast` and every node is checked against a small grammar **before** any
sympy object is built; the sympy expression is then assembled node by node.

Grammar: numbers, the variable names the caller allows (``tau`` for kernels,
``t`` for signals), ``pi``, the operators ``+ - * / ** ^``, parentheses and the
functions ``sin cos exp sinh cosh``.
"""

from __future__ import annotations

import ast
import math

import sympy as sp

from ..errors import ExpressionError

__all__ = ["parse_expression", "ALLOWED_FUNCTIONS", "TAU", "T"]

TAU = sp.Symbol("tau", real=True)
T = sp.Symbol("t", real=True)

ALLOWED_FUNCTIONS = {
    "sin": sp.sin,
    "cos": sp.cos,
    "exp": sp.exp,
    "sinh": sp.sinh,
    "cosh": sp.cosh,
}
_CONSTANTS = {"pi": sp.pi}
_MAX_LENGTH = 4000
_MAX_EXPONENT = 64
_MAX_DIGITS = 300
_MAX_FUNCTION_POWER = 12
_MAX_EXPANDED_TERMS = 100

_GRAMMAR = ("numbers, {vars}, pi, + - * / ** ^, parentheses and the functions "
            "sin, cos, exp, sinh, cosh")


def parse_expression(text, *, variables=("tau",), name: str = "expression",
                     exact: bool = False) -> sp.Expr:
    """Parse ``text`` into a sympy expression under the whitelist grammar.

    Parameters
    ----------
    text : str or int or float
        The expression, e.g. ``"10*exp(tau)*sin(20*tau)"``.  Numbers are accepted as is.
    variables : tuple of str
        Variable names allowed in the expression (``"tau"`` or ``"t"``).
    name : str
        Where the expression came from, for error messages.
    exact : bool
        Read every decimal as the rational it spells (``"0.3"`` -> 3/10) instead of a
        float (used by the proofs, :mod:`krasovskii.proofs`).

    Returns
    -------
    sympy.Expr

    Raises
    ------
    ExpressionError
        If the text is not a string or number, does not parse, or uses anything outside
        the grammar.  Nothing in the text is ever evaluated as Python.
    """
    symbols = {v: (TAU if v == "tau" else T if v == "t" else sp.Symbol(v, real=True))
               for v in variables}
    grammar = _GRAMMAR.format(vars=", ".join(variables))
    if isinstance(text, bool):
        raise ExpressionError(f"{name}: expected an expression, got a boolean")
    if isinstance(text, (int, float)):
        if text != text or text in (float("inf"), float("-inf")):
            raise ExpressionError(f"{name}: expected a finite number, got {text}")
        if isinstance(text, float):
            return sp.Rational(repr(text)) if exact else sp.Float(text)
        return sp.Integer(text)
    if not isinstance(text, str):
        raise ExpressionError(f"{name}: expected an expression string, got {type(text).__name__}")
    if len(text) > _MAX_LENGTH:
        raise ExpressionError(f"{name}: expression longer than {_MAX_LENGTH} characters")
    src = text.replace("^", "**").strip()
    if not src:
        raise ExpressionError(f"{name}: empty expression")
    try:
        tree = ast.parse(src, mode="eval")
    except SyntaxError:
        raise ExpressionError(f"{name}: cannot parse {text!r}; allowed: {grammar}") from None
    return _build(tree.body, symbols, name, text, grammar, src if exact else None)


def _power_degree(expr) -> float:
    """The largest product of exponents along nested powers in ``expr`` (1 if none)."""
    best = 1.0
    for p in expr.atoms(sp.Pow):
        if p.exp.is_number and not p.base.is_number:
            best = max(best, abs(complex(p.exp.evalf())) * _power_degree(p.base))
    return best


def _build(node, symbols, name, text, grammar, exact_src=None):
    def fail(what):
        raise ExpressionError(f"{name}: {what} is not allowed in {text!r}; allowed: {grammar}")

    if isinstance(node, ast.Constant):
        v = node.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            fail(f"the constant {v!r}")
        if isinstance(v, float) and not math.isfinite(v):
            fail(f"the non-finite number {v!r}")
        if isinstance(v, int) and abs(v) > 10 ** _MAX_DIGITS:
            fail(f"a number with more than {_MAX_DIGITS} digits")
        if isinstance(v, int):
            return sp.Integer(v)
        if exact_src is not None:  # the rational the literal spells, from its own text
            return sp.Rational(ast.get_source_segment(exact_src, node).replace("_", ""))
        return sp.Float(v)
    if isinstance(node, ast.Name):
        if node.id in symbols:
            return symbols[node.id]
        if node.id in _CONSTANTS:
            return _CONSTANTS[node.id]
        fail(f"the name {node.id!r}")
    if isinstance(node, ast.UnaryOp):
        operand = _build(node.operand, symbols, name, text, grammar, exact_src)
        if isinstance(node.op, ast.USub):
            return -operand
        if isinstance(node.op, ast.UAdd):
            return operand
        fail(f"the operator {type(node.op).__name__}")
    if isinstance(node, ast.BinOp):
        ops = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
               ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
               ast.Pow: lambda a, b: a ** b}
        op = ops.get(type(node.op))
        if op is None:
            fail(f"the operator {type(node.op).__name__}")
        left = _build(node.left, symbols, name, text, grammar, exact_src)
        right = _build(node.right, symbols, name, text, grammar, exact_src)
        if isinstance(node.op, ast.Pow) and right.is_number:
            if abs(complex(right.evalf())) > _MAX_EXPONENT:
                fail(f"an exponent larger than {_MAX_EXPONENT}")
            if not left.is_number and not left.is_Symbol:
                # a power of a function of tau expands into many terms (kernels become
                # exponential polynomials of growing size): bound the total degree,
                # nested powers included, so a short entry cannot demand a huge basis
                e = abs(complex(right.evalf()))
                if e * _power_degree(left) > _MAX_FUNCTION_POWER:
                    fail(f"a power of a function of tau of total degree above {_MAX_FUNCTION_POWER}")
                if isinstance(left, sp.Add) and float(e).is_integer() and \
                        math.comb(len(left.args) + int(e) - 1, int(e)) > _MAX_EXPANDED_TERMS:
                    fail(f"a power that expands into more than {_MAX_EXPANDED_TERMS} terms")
            if left.is_number:
                # bound the size of constant powers, so nesting cannot build huge numbers:
                # log10 |left ** right| = right * log10 |left|
                mag = abs(complex(left.evalf(15)))
                if mag > 0 and abs(complex(right.evalf(15))) * abs(math.log10(mag)) > _MAX_DIGITS:
                    fail(f"a constant power larger than 1e{_MAX_DIGITS}")
        if isinstance(node.op, ast.Div) and right.is_number and right == 0:
            fail("division by zero")
        return op(left, right)
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in ALLOWED_FUNCTIONS:
            if isinstance(node.func, ast.Name):
                fail(f"the function {node.func.id!r}")
            if isinstance(node.func, ast.Attribute):
                fail(f"the method call .{node.func.attr}()")
            fail("a call of a computed function")
        if node.keywords or len(node.args) != 1:
            fail(f"{node.func.id}() with other than one argument")
        return ALLOWED_FUNCTIONS[node.func.id](_build(node.args[0], symbols, name, text, grammar, exact_src))
    fail(f"the syntax {type(node).__name__}")
