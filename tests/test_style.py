"""Code rules a linter does not check for us: every public function and method of the package states the
types of its parameters and its return (``__init__``: parameters only)."""

import ast
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "barc_bench"


def _unannotated(tree: ast.Module, path: Path) -> list[str]:
    out = []

    def visit(node: ast.AST, public: bool, owner: str = "") -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.ClassDef):
                visit(child, public and not child.name.startswith("_"), f"{child.name}.")
            elif isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                if not public or (child.name.startswith("_") and child.name != "__init__"):
                    continue  # private functions and anything nested inside a function are exempt
                args = child.args.posonlyargs + child.args.args + child.args.kwonlyargs
                missing = [a.arg for a in args if a.annotation is None and a.arg not in ("self", "cls")]
                if missing or (child.returns is None and child.name != "__init__"):
                    where = f"{path.relative_to(PACKAGE.parent)}:{child.lineno} {owner}{child.name}"
                    out.append(where + (f" (parameters {missing})" if missing else " (return)"))

    visit(tree, True)
    return out


def test_public_functions_have_type_hints():
    problems = []
    for path in sorted(PACKAGE.rglob("*.py")):
        problems += _unannotated(ast.parse(path.read_text()), path)
    assert not problems, "public functions without type hints:\n" + "\n".join(problems)


def test_the_check_finds_a_missing_hint(tmp_path):
    src = (
        "def f(x) -> int:\n    return x\n\n"
        "def _g(y):\n    return y\n\n"
        "class A:\n    def m(self, z: int):\n        pass\n"
    )
    path = PACKAGE / "example.py"  # only its relative name is used
    found = _unannotated(ast.parse(src), path)
    assert found == ["barc_bench/example.py:1 f (parameters ['x'])", "barc_bench/example.py:8 A.m (return)"]


def _imports(path: Path) -> set[str]:
    """The ``barc_bench`` modules a file imports (at the top or inside functions)."""
    found = set()
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):  # typing-only imports (``if TYPE_CHECKING:``) are no arrows at run time
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            node.body = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
    return {m for m in found if m.startswith("barc_bench.")}


def test_no_import_points_up_to_the_paper_layer_or_from_viz_to_benchmark():
    """The paper layer (claims, figures, reports) sits on the benchmark; only the CLI imports it. The benchmark
    draws no figures, and the figures' helpers (``viz``) use no benchmark module."""
    problems = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        imports = _imports(path)
        if not rel.startswith(("paper/", "cli/")):
            problems += [f"{rel} imports {m}" for m in imports if m.startswith("barc_bench.paper")]
        if rel.startswith("benchmark/"):
            problems += [f"{rel} imports {m}" for m in imports if m.startswith("barc_bench.viz")]
        if rel.startswith("viz/"):
            problems += [f"{rel} imports {m}" for m in imports if m.startswith("barc_bench.benchmark")]
    assert not problems, "\n".join(problems)


# The package's layers, bottom to top: a module may import its own layer and those below, never above.
LAYERS = (
    ("specbase", "specchecks", "kindbase", "spec", "numerics", "progress"),
    ("sim",),
    ("envs", "models", "reach", "suite"),
    ("kinds",),  # the task-kind plug-ins: each builds its simulator, task logic and models
    ("rl",),
    ("curricula",),
    ("experiment",),
    ("benchmark", "viz", "pretrained"),
    ("paper", "demo"),
    ("cli", "__init__"),
)
# Arrows up allowed as exceptions: none.
UPWARD_EXCEPTIONS: set[tuple[str, str]] = set()


def _layer(name: str) -> int:
    return next(i for i, names in enumerate(LAYERS) if name in names)


def test_no_import_points_up_the_layers():
    problems = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        mine = _layer(rel.split("/")[0].removesuffix(".py"))
        for module in _imports(path):
            top = module.split(".")[1]
            if top in {n for names in LAYERS for n in names} and _layer(top) > mine:
                if (rel, module) not in UPWARD_EXCEPTIONS and (rel, module.rsplit(".", 1)[0]) not in UPWARD_EXCEPTIONS:
                    problems.append(f"{rel} imports {module} (layer {_layer(top)} above {mine})")
    assert not problems, "\n".join(sorted(set(problems)))


def test_nothing_a_kind_is_made_of_reads_the_kind_registry():
    """A kind's parts (its folder's modules but the one that registers it, and what every kind's parts share:
    ``sim``, ``models.base``) read their layout from the kind's own layout module, never from the registry."""
    registry = re.compile(r"\bKINDS\b|\btask_kind\b|\bdisturbance_of\b|\bregister_kind\b")
    parts = [p for p in (PACKAGE / "kinds").rglob("*.py") if p.parent != PACKAGE / "kinds" and p.name != "__init__.py"]
    parts += [*(PACKAGE / "sim").glob("*.py"), PACKAGE / "models" / "base.py"]
    assert len(parts) >= 14
    found = [f"{p.relative_to(PACKAGE)}: {m.group()}" for p in parts for m in registry.finditer(p.read_text())]
    assert not found, found
    folders = sorted(p.name for p in (PACKAGE / "kinds").iterdir() if (p / "__init__.py").is_file())
    assert folders == ["car", "planar_quad"]
    for folder in folders:  # one folder per kind: its layout, kind, physics and MJCF, task logic and model
        have = {p.name for p in (PACKAGE / "kinds" / folder).iterdir()}
        assert {"layout.py", "kind.py", "physics.py", "task.py", "model.py", f"{folder}.xml"} <= have, folder


def test_contributing_draws_the_layers_of_this_test():
    """CONTRIBUTING's drawing of the layers (its ``text`` block after "The layers") is LAYERS, top to bottom."""
    text = (PACKAGE.parent / "CONTRIBUTING.md").read_text()
    block = text.split("**The layers**", 1)[1].split("```text\n", 1)[1].split("```", 1)[0]
    rows, names = [], []
    for line in block.splitlines():
        left = line[:47].strip()
        names += [n.strip() for n in left.split(",") if n.strip()]
        if not left.endswith(","):
            rows.append(tuple(names))
            names = []
    assert tuple(reversed(rows)) == LAYERS


def _module_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports (at the top or inside functions, typing-only imports aside);
    an import of a package's own parent package is no arrow (Python runs the parent first anyway)."""
    mods = {}
    for path in PACKAGE.rglob("*.py"):
        name = path.with_suffix("").relative_to(PACKAGE.parent).as_posix().replace("/", ".")
        mods[name.removesuffix(".__init__")] = path
    graph = {}
    for name, path in mods.items():
        deps = {m if m in mods else m.rsplit(".", 1)[0] for m in _imports(path)}
        graph[name] = {d for d in deps if d in mods and d != name and not name.startswith(d + ".")}
    return graph


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_circles_even_inside_functions():
    assert _circles(_module_graph()) == []
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]  # the check finds one
