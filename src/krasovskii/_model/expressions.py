"""A whitelist parser for the expressions found in system files.

Expressions are *data, never code*.  ``sympy.sympify`` and ``parse_expr`` call
Python's ``eval`` on their input, so a system file entry such as
``__import__('os').system('...')`` would run.  Here the text is parsed with
:mod:`ast` and every node is checked against a small grammar **before** any
sympy object is built; the sympy expression is then assembled node by node.

Grammar: numbers, the variable names the caller allows (``tau`` for kernels,
``t`` for signals), ``pi``, the operators ``+ - * / ** ^``, parentheses and the
functions ``sin cos exp sinh cosh``.

sympy is imported on first use only (it costs ~0.4 s): ``TAU``, ``T`` and
``ALLOWED_FUNCTIONS`` are module attributes built on first access, and
:mod:`~krasovskii._model.numeric_expressions` evaluates the common simple expressions
(and their derivative) with numpy alone.
"""

from __future__ import annotations

import ast
import math
from typing import TYPE_CHECKING

from .. import _limits as limits
from .._errors import ExpressionError
from .._limits import ExpressionLimitError

if TYPE_CHECKING:  # annotations only: sympy is imported when an expression is parsed
    import sympy as sp

#: also offered, built with sympy when first asked for (PEP 562 ``__getattr__`` below):
#: ``TAU``, ``T`` and ``ALLOWED_FUNCTIONS``
__all__ = ["parse_expression"]

_SYMPY_NAMES = {}  # TAU, T, ALLOWED_FUNCTIONS, _CONSTANTS once sympy is loaded


def _sympy_names() -> dict:
    if not _SYMPY_NAMES:
        import sympy as sp
        _SYMPY_NAMES.update(
            TAU=sp.Symbol("tau", real=True), T=sp.Symbol("t", real=True),
            ALLOWED_FUNCTIONS={"sin": sp.sin, "cos": sp.cos, "exp": sp.exp,
                               "sinh": sp.sinh, "cosh": sp.cosh},
            _CONSTANTS={"pi": sp.pi})
    return _SYMPY_NAMES


def __getattr__(name):  # PEP 562: the sympy symbols are built when first asked for
    if name in ("TAU", "T", "ALLOWED_FUNCTIONS", "_CONSTANTS"):
        return _sympy_names()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


FUNCTION_NAMES = ("sin", "cos", "exp", "sinh", "cosh")
MAX_LENGTH = 4000
_MAX_EXPONENT = 64
_MAX_DIGITS = 300
_MAX_FUNCTION_POWER = 12
_MAX_EXPANDED_TERMS = 100
# operators that chain without nesting: a + b - c + ... and a * b / c * ... are one level
_CHAINS = {ast.Add: "add", ast.Sub: "add", ast.Mult: "mul", ast.Div: "mul"}

_GRAMMAR = ("numbers, {vars}, pi, + - * / ** ^, parentheses and the functions "
            "sin, cos, exp, sinh, cosh")


def _short(text, width: int = 60) -> str:
    """``repr(text)``, cut to about ``width`` characters (messages stay short and on one line)."""
    r = repr(text)
    return r if len(r) <= width else r[:width - 5] + "...'" + f" ({len(text)} characters)"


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
        Read every decimal literal as the rational it spells (``"0.1"`` -> 1/10, also
        beyond 17 digits) instead of a float: the exact function the text denotes, as the
        exact model (:mod:`~krasovskii._model.exact_modes`) and the proofs use it.  A
        number given as a float (not a text) is the decimal its ``repr`` spells.

    Returns
    -------
    sympy.Expr

    Raises
    ------
    ExpressionError
        If the text is not a string or number, does not parse, or uses anything outside
        the grammar.  Nothing in the text is ever evaluated as Python.
    ExpressionLimitError
        (an :class:`ExpressionError` and a :class:`~krasovskii._limits.LimitError`) if the
        text is longer than the limit ``expression_length``, its syntax tree deeper than
        ``expression_depth`` (a chain ``a + b - c + ...`` or ``a * b / c`` counts as one
        level, so long sums are fine) or its functions nested deeper than
        ``function_nesting`` (see :mod:`krasovskii._limits`).  These are checked before any
        sympy object is built, so no input reaches Python's or sympy's recursion limit.
        Every constant must also stay below 1e300 in magnitude (``exp(exp(exp(10)))`` is
        refused: sympy would take unbounded time to evaluate it).
    """
    import sympy as sp
    names = _sympy_names()
    symbols = {v: (names["TAU"] if v == "tau" else names["T"] if v == "t"
                   else sp.Symbol(v, real=True)) for v in variables}
    grammar = _GRAMMAR.format(vars=", ".join(variables))
    if isinstance(text, bool):
        raise ExpressionError(f"{name}: expected an expression, got a boolean")
    if isinstance(text, (int, float)):
        if isinstance(text, int) and abs(text) > 10 ** _MAX_DIGITS:
            raise ExpressionError(f"{name}: expected a number below 1e{_MAX_DIGITS}, got an "
                                  f"integer of {len(str(abs(text)))} digits")
        if text != text or text in (float("inf"), float("-inf")):
            raise ExpressionError(f"{name}: expected a finite number, got {text}")
        if isinstance(text, float):
            return sp.Rational(repr(text)) if exact else sp.Float(text)
        return sp.Integer(text)
    if not isinstance(text, str):
        raise ExpressionError(f"{name}: expected an expression string, got {type(text).__name__}")
    limits.check("expression_length", len(text), name, error=ExpressionLimitError)
    src = text.replace("^", "**").strip()
    if not src:
        raise ExpressionError(f"{name}: empty expression")
    # ast.parse recurses once per bracket and per unary operator: bound both first
    limits.check("expression_depth", _lexical_depth(src), name, error=ExpressionLimitError)
    try:
        tree = ast.parse(src, mode="eval")
    except (SyntaxError, ValueError):  # ValueError: null bytes
        raise ExpressionError(f"{name}: cannot parse {_short(text)}; allowed: {grammar}") from None
    except (RecursionError, MemoryError):  # pragma: no cover - bounded by _lexical_depth
        raise ExpressionLimitError(
            f"{name}: {_short(text)} is nested too deeply to parse (limit "
            f"{limits.value('expression_depth'):g} levels)") from None
    depth, nesting = _tree_shape(tree.body)
    limits.check("expression_depth", depth, name, error=ExpressionLimitError)
    limits.check("function_nesting", nesting, name, error=ExpressionLimitError)
    try:
        return _build(tree.body, symbols, name, text, grammar, src if exact else None)
    except RecursionError:  # pragma: no cover - depth is bounded above
        raise ExpressionLimitError(
            f"{name}: {_short(text)} is nested too deeply (limit "
            f"{limits.value('expression_depth'):g} levels)") from None


def _lexical_depth(src: str) -> int:
    """The depth read off the text before parsing: the deepest bracket nesting plus the
    longest run of signs (each a unary operator).  It bounds how deeply ``ast.parse``
    recurses (redundant brackets count, although the syntax tree drops them)."""
    depth = best = run = 0
    for ch in src:
        if ch in "([{":
            depth += 1
            best = max(best, depth)
        elif ch in ")]}":
            depth -= 1
        if ch in "+-~":
            run += 1
            best = max(best, run + max(depth, 0))
        elif not ch.isspace():
            run = 0
    return best


def _tree_shape(root):
    """(depth, function nesting) of an expression tree, computed without recursion.

    The depth counts a chain of the same additive (``+ -``) or multiplicative (``* /``)
    operators, as Python parses ``a + b + c`` = ``(a + b) + c``, as one level.
    """
    best_depth = best_nest = 0
    stack = [(root, 1, 0)]
    while stack:
        node, d, f = stack.pop()
        best_depth = max(best_depth, d)
        if isinstance(node, ast.BinOp):
            chain = _CHAINS.get(type(node.op))
            left = node.left
            same = (chain is not None and isinstance(left, ast.BinOp)
                    and _CHAINS.get(type(left.op)) == chain)
            stack.append((left, d if same else d + 1, f))
            stack.append((node.right, d + 1, f))
        elif isinstance(node, ast.Call):
            best_nest = max(best_nest, f + 1)
            for child in node.args:
                stack.append((child, d + 1, f + 1))
        else:
            for child in ast.iter_child_nodes(node):
                if isinstance(child, ast.expr):
                    stack.append((child, d + 1, f))
    return best_depth, best_nest


def _power_degree(expr) -> float:
    """The largest product of exponents along nested powers in ``expr`` (1 if none)."""
    import sympy as sp
    best = 1.0
    for p in expr.atoms(sp.Pow):
        if p.exp.is_number and not p.base.is_number:
            best = max(best, abs(_value(p.exp)) * _power_degree(p.base))
    return best


def _value(x) -> complex:
    """The value of a sympy number as a complex; inf if it does not fit a float."""
    try:
        v = complex(x.evalf(15))
    except (TypeError, ValueError, OverflowError, ZeroDivisionError):
        return complex(math.inf)
    return v if math.isfinite(v.real) and math.isfinite(v.imag) else complex(math.inf)


def _chain(node, kind):
    """The operands of a left-nested chain a op b op c ... of one kind, with their ops."""
    items = []
    while isinstance(node, ast.BinOp) and _CHAINS.get(type(node.op)) == kind:
        items.append((type(node.op), node.right))
        node = node.left
    items.append((None, node))
    items.reverse()
    return items


def _build(node, symbols, name, text, grammar, src=None):
    import sympy as sp
    ALLOWED_FUNCTIONS, _CONSTANTS = _sympy_names()["ALLOWED_FUNCTIONS"], _sympy_names()["_CONSTANTS"]

    def fail(what):
        raise ExpressionError(
            f"{name}: {what} is not allowed in {_short(text)}; allowed: {grammar}")

    def build(child):
        out = _build(child, symbols, name, text, grammar, src)
        if out.is_number and not abs(_value(out)) <= 10.0 ** _MAX_DIGITS:
            fail(f"a constant larger than 1e{_MAX_DIGITS} (or not finite)")
        return out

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
        if src is not None:  # exact: the rational the literal spells
            return sp.Rational(ast.get_source_segment(src, node).replace("_", ""))
        return sp.Float(v)
    if isinstance(node, ast.Name):
        if node.id in symbols:
            return symbols[node.id]
        if node.id in _CONSTANTS:
            return _CONSTANTS[node.id]
        fail(f"the name {node.id!r}")
    if isinstance(node, ast.UnaryOp):
        if not isinstance(node.op, (ast.USub, ast.UAdd)):
            fail(f"the operator {type(node.op).__name__}")
        operand = build(node.operand)
        return -operand if isinstance(node.op, ast.USub) else operand
    if isinstance(node, ast.BinOp):
        kind = _CHAINS.get(type(node.op))
        if kind is not None:
            # a + b - c + ... (or a * b / c ...) built in one go: no recursion along the
            # chain, and one sympy Add / Mul instead of n nested ones
            items = _chain(node, kind)
            terms, dens = [], []
            for op, child in items:
                x = build(child)
                if op is ast.Div:
                    if x.is_number and x == 0:
                        fail("division by zero")
                    dens.append(x)
                elif op is ast.Sub:
                    terms.append(-x)
                else:
                    terms.append(x)
            out = sp.Add(*terms) if kind == "add" else sp.Mul(*terms) / sp.Mul(*dens)
            if out.is_number and not abs(_value(out)) <= 10.0 ** _MAX_DIGITS:
                fail(f"a constant larger than 1e{_MAX_DIGITS} (or not finite)")
            return out
        if not isinstance(node.op, ast.Pow):
            fail(f"the operator {type(node.op).__name__}")
        left = build(node.left)
        right = build(node.right)
        if right.is_number:
            e = abs(_value(right))
            if e > _MAX_EXPONENT:
                fail(f"an exponent larger than {_MAX_EXPONENT}")
            if not left.is_number and not left.is_Symbol:
                # a power of a function of tau expands into many terms (kernels become
                # exponential polynomials of growing size): bound the total degree,
                # nested powers included, so a short entry cannot demand a huge basis
                if e * _power_degree(left) > _MAX_FUNCTION_POWER:
                    fail(f"a power of a function of tau of total degree above {_MAX_FUNCTION_POWER}")
                if isinstance(left, sp.Add) and float(e).is_integer() and \
                        math.comb(len(left.args) + int(e) - 1, int(e)) > _MAX_EXPANDED_TERMS:
                    fail(f"a power that expands into more than {_MAX_EXPANDED_TERMS} terms")
            if left.is_number:
                # bound the size of constant powers, so nesting cannot build huge numbers:
                # log10 |left ** right| = right * log10 |left|
                mag = abs(_value(left))
                if mag > 0 and e * abs(math.log10(mag)) > _MAX_DIGITS:
                    fail(f"a constant power larger than 1e{_MAX_DIGITS}")
                if mag == 0 and _value(right).real < 0:
                    fail("division by zero")
        out = left ** right
        if out.is_number and not abs(_value(out)) <= 10.0 ** _MAX_DIGITS:
            fail(f"a constant larger than 1e{_MAX_DIGITS} (or not finite)")
        return out
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in ALLOWED_FUNCTIONS:
            if isinstance(node.func, ast.Name):
                fail(f"the function {node.func.id!r}")
            if isinstance(node.func, ast.Attribute):
                fail(f"the method call .{node.func.attr}()")
            fail("a call of a computed function")
        if node.keywords or len(node.args) != 1:
            fail(f"{node.func.id}() with other than one argument")
        arg = build(node.args[0])
        out = ALLOWED_FUNCTIONS[node.func.id](arg)
        if out.is_number and not abs(_value(out)) <= 10.0 ** _MAX_DIGITS:
            fail(f"a constant larger than 1e{_MAX_DIGITS} (or not finite)")
        return out
    fail(f"the syntax {type(node).__name__}")
