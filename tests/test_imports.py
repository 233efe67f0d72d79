"""The planner's sub-packages are used through their public `__init__`, and planner/ imports nothing lazily.

Read from the source with ast, so a test fails by naming each import that breaks the rule.
"""

import ast
import importlib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: the planner's sub-packages: outside each, only the names its __init__ lists in __all__
SUBPACKAGES = sorted(p.parent.name for p in (REPO / "planner").glob("*/__init__.py"))
#: the code that uses them: the product, its benchmarks and its tests
USERS = ["app", "benchmarks", "bridge", "glovebox", "planner", "planner_service", "records", "tests", "wire"]


def _sources():
    for top in USERS:
        for path in sorted((REPO / top).rglob("*.py")):
            yield path, ast.parse(path.read_text(), filename=str(path))


def _home(path: Path) -> str | None:
    """planner.physics for planner/physics/check.py; None outside a sub-package."""
    rel = path.relative_to(REPO).parts
    return f"planner.{rel[1]}" if rel[0] == "planner" and len(rel) > 2 else None


def _past_init(path: Path, tree: ast.AST) -> list[str]:
    home, out = _home(path), []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            modules = [(node.module, [a.name for a in node.names])]
        elif isinstance(node, ast.Import):
            modules = [(a.name, []) for a in node.names]
        else:
            continue
        for module, names in modules:
            parts = module.split(".")
            if parts[0] != "planner" or len(parts) < 2 or parts[1] not in SUBPACKAGES:
                continue
            package = f"planner.{parts[1]}"
            where = f"{path.relative_to(REPO)}:{node.lineno}"
            if package == home:
                continue
            if len(parts) > 2:
                out.append(f"{where}: imports {module}, past {package}'s __init__")
            public = importlib.import_module(package).__all__
            out += [f"{where}: {package}.{n} is not in its __all__" for n in names if n not in public]
    return out


def test_no_module_outside_a_sub_package_imports_past_its_init():
    found = [line for path, tree in _sources() for line in _past_init(path, tree)]
    assert not found, "\n".join(found)


def test_every_public_name_of_a_sub_package_is_there():
    for name in SUBPACKAGES:
        package = importlib.import_module(f"planner.{name}")
        missing = [n for n in package.__all__ if not hasattr(package, n)]
        assert not missing, f"planner.{name}.__all__ lists {missing}, which it does not define"


def _lazy(tree: ast.AST, lines: list[str]) -> list[int]:
    """Line numbers of imports inside a function that no comment names as an optional dependency."""
    out = []
    for fn in ast.walk(tree):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                around = " ".join(lines[max(node.lineno - 3, 0) : node.lineno])
                if "optional" not in around:
                    out.append(node.lineno)
    return out


def test_no_lazy_import_inside_a_function_in_the_planner():
    found = []
    for path in sorted((REPO / "planner").rglob("*.py")):
        text = path.read_text()
        found += [f"{path.relative_to(REPO)}:{n}" for n in _lazy(ast.parse(text), text.splitlines())]
    assert not found, "imports inside functions: " + ", ".join(found)


def test_the_checks_find_what_they_look_for():
    """Each rule, on a module written to break it: the checks above can fail."""
    path = REPO / "app" / "example.py"
    tree = ast.parse("from planner.physics.check import Checker\nfrom planner.nlp import _devnull\n")
    assert len(_past_init(path, tree)) == 2
    inside = REPO / "planner" / "physics" / "example.py"
    assert _past_init(inside, ast.parse("from planner.physics.check import Checker\n")) == []
    text = "def f():\n    import planner.nlp\n\n\ndef g():\n    # mujoco: an optional dependency\n    import mujoco\n"
    assert _lazy(ast.parse(text), text.splitlines()) == [2]
