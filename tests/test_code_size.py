"""Size limits of the library (STYLE.md): no function over 80 lines, no module over 500 lines in irod_mb/.

A function's length is counted from its ``def`` line (decorators excluded) to its
last line, docstring included, as :mod:`ast` reports them. ``ALLOWED`` lists
today's offenders, each with its size, in modules whose split is another
session's task; an entry must be removed once its offender is fixed (the test
fails on stale entries, so the list can only shrink).
"""

from __future__ import annotations

import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "irod_mb"
MAX_FUNCTION_LINES = 80
MAX_MODULE_LINES = 500

#: ``"path" -> lines`` for modules and ``"path:qualified.name" -> lines`` for functions.
ALLOWED: dict[str, int] = {
}


def _functions(tree: ast.AST, prefix: str = ""):
    """``(qualified name, node)`` of every function, methods and nested functions included."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield prefix + node.name, node
            yield from _functions(node, prefix + node.name + ".")
        elif isinstance(node, ast.ClassDef):
            yield from _functions(node, prefix + node.name + ".")
        else:
            yield from _functions(node, prefix)


def measure(root: pathlib.Path = PACKAGE, base: pathlib.Path = ROOT) -> dict[str, int]:
    """Every module and function over its limit under ``root``, keyed as in :data:`ALLOWED`."""
    found = {}
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(base).as_posix()
        text = path.read_text(encoding="utf-8")
        n = len(text.splitlines())
        if n > MAX_MODULE_LINES:
            found[rel] = n
        for name, node in _functions(ast.parse(text)):
            length = node.end_lineno - node.lineno + 1
            if length > MAX_FUNCTION_LINES:
                found[f"{rel}:{name}"] = length
    return found


def test_no_new_long_function_or_module():
    over = measure()
    new = {k: v for k, v in over.items() if k not in ALLOWED}
    grown = {k: (ALLOWED[k], v) for k, v in over.items() if k in ALLOWED and v > ALLOWED[k]}
    limits = f"{MAX_FUNCTION_LINES} lines a function, {MAX_MODULE_LINES} a module"
    assert not new, f"over the limits ({limits}): {new}"
    assert not grown, f"allowed offenders grew (allowed, now): {grown}"


def test_allow_list_has_no_stale_entries():
    over = measure()
    stale = sorted(k for k in ALLOWED if k not in over)
    assert not stale, f"fixed, remove from ALLOWED: {stale}"


def test_the_measure_catches_a_long_method_nested_function_and_module(tmp_path):
    pkg = tmp_path / "irod_mb"
    pkg.mkdir()
    at_limit = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES - 1))
    over = "\n".join(f"        x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    (pkg / "ok.py").write_text(f"def f():\n{at_limit}\n")                  # exactly 80 lines
    (pkg / "big.py").write_text(f"class C:\n    def m(self):\n{over}\n" + "\n" * (MAX_MODULE_LINES - 80))
    inner = "\n".join(f"        y{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    (pkg / "nested.py").write_text(f"def outer():\n    def inner():\n{inner}\n    return inner\n")
    found = measure(pkg, tmp_path)
    assert found == {"irod_mb/big.py": MAX_MODULE_LINES + 2, "irod_mb/big.py:C.m": MAX_FUNCTION_LINES + 1,
                     "irod_mb/nested.py:outer": MAX_FUNCTION_LINES + 3,
                     "irod_mb/nested.py:outer.inner": MAX_FUNCTION_LINES + 1}
