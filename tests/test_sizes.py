"""Unit sizes: no module of the package over 400 lines and no function over 60. The units still
over are listed below with their size today; a listed unit may shrink but not grow, and leaves the list once
it is within the limits, so the list only ever gets shorter."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "barc_bench"
MAX_FILE_LINES = 400
MAX_FUNCTION_LINES = 60

# path -> lines today (none left: every module is within the limit)
OVERSIZED_FILES: dict[str, int] = {}
# path:qualified name -> lines today (none left: every function is within the limit)
OVERSIZED_FUNCTIONS: dict[str, int] = {}


def function_sizes(tree: ast.Module) -> dict[str, int]:
    """Qualified name (``Class.method``, ``outer.inner``) -> lines, for every function of a module."""
    sizes = {}

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
                name = prefix + child.name
                if not isinstance(child, ast.ClassDef):
                    sizes[name] = child.end_lineno - child.lineno + 1
                visit(child, name + ".")

    visit(tree, "")
    return sizes


def _measure() -> tuple[dict[str, int], dict[str, int]]:
    files, functions = {}, {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        src = path.read_text()
        files[rel] = len(src.splitlines())
        functions.update({f"{rel}:{name}": n for name, n in function_sizes(ast.parse(src)).items()})
    return files, functions


def _check(sizes: dict[str, int], limit: int, listed: dict[str, int], what: str) -> list[str]:
    problems = []
    for unit, n in sizes.items():
        if n > limit and unit not in listed:
            problems.append(f"{unit}: {n} lines, over the {limit}-line limit for a {what}")
        elif unit in listed and n > listed[unit]:
            problems.append(f"{unit}: grew to {n} lines (listed at {listed[unit]}; split it instead)")
    for unit, n in listed.items():
        if unit not in sizes:
            problems.append(f"{unit}: listed but gone; drop it from the list")
        elif sizes[unit] <= limit:
            problems.append(f"{unit}: now {sizes[unit]} lines, within the limit; drop it from the list")
        elif sizes[unit] < n:
            problems.append(f"{unit}: shrank to {sizes[unit]} lines; lower its listed size")
    return problems


def test_modules_and_functions_within_the_size_limits():
    files, functions = _measure()
    problems = _check(files, MAX_FILE_LINES, OVERSIZED_FILES, "module")
    problems += _check(functions, MAX_FUNCTION_LINES, OVERSIZED_FUNCTIONS, "function")
    assert not problems, "\n".join(problems)


def test_the_check_finds_a_long_function_and_a_grown_one():
    tree = ast.parse("class A:\n    def f(self):\n" + "        x = 1\n" * 70 + "\ndef g():\n    pass\n")
    sizes = {f"m.py:{k}": v for k, v in function_sizes(tree).items()}
    assert sizes == {"m.py:A.f": 71, "m.py:g": 2}
    assert _check(sizes, 60, {}, "function") == ["m.py:A.f: 71 lines, over the 60-line limit for a function"]
    assert "grew" in _check(sizes, 60, {"m.py:A.f": 65}, "function")[0]
    assert "within the limit" in _check(sizes, 60, {"m.py:A.f": 71, "m.py:g": 2}, "function")[0]
