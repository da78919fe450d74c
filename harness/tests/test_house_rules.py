"""The harness's house rules (issue 19, ARCHITECTURE.md "The Python side"), checked on its source.

- the rooms (the top-level modules and packages of ``tvharness``) import each other
  without a cycle;
- at most :data:`MAX_LOCAL_IMPORTS` imports of harness modules inside functions (an
  import inside a function hides a cycle; third-party ones, e.g. dask, casadi, osqp,
  matplotlib, may stay lazy);
- only ``tvharness.commands`` parses arguments (argparse) and prints;
- no module uses another module's private names (``_name``);
- no function is longer than :data:`MAX_LINES` lines unless its docstring says why
  (the words "Longer than 80 lines because").

Each check is a function over parsed sources; the tests run them on the harness and, so
that they can fail, on small packages that break each rule.
"""
from __future__ import annotations

import ast
from pathlib import Path

import tvharness

PKG = Path(tvharness.__file__).parent
#: modules that only re-export what moved (old import paths); no harness module imports them
COMPAT = {"tvharness.runner", "tvharness.variables", "tvharness.cli"}
MAX_LOCAL_IMPORTS = 5
MAX_LINES = 80
LONG_REASON = "Longer than 80 lines because"
#: private names of the standard library that a module may call
STDLIB_PRIVATE = {"_exit", "_getframe"}


def sources(root: Path = PKG, package: str = "tvharness") -> dict:
    """``{module name: (path, ast, is_package)}`` of every module under ``root``."""
    out = {}
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root).with_suffix("")
        parts = [package, *rel.parts]
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        out[".".join(parts)] = (p, ast.parse(p.read_text(encoding="utf-8")), is_pkg)
    return out


def imported(mods: dict, name: str, is_pkg: bool, node) -> list[str]:
    """The harness modules an import statement of module ``name`` imports."""
    root = name.split(".")[0]
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == root]
    if node.level:
        base = name.split(".") if is_pkg else name.split(".")[:-1]
        base = base[:len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if target.split(".")[0] != root:
        return []
    return [f"{target}.{a.name}" if f"{target}.{a.name}" in mods else target for a in node.names]


def room(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "(package)"


def entry_point(module: str) -> bool:
    return module.endswith(".__main__")


def room_graph(mods: dict) -> dict:
    """``{room: {rooms it imports}}`` over every import (module level and in functions) of
    every module but the entry points (``__main__``) and the compatibility re-exports."""
    g: dict = {}
    for name, (_, tree, is_pkg) in mods.items():
        if entry_point(name) or name in COMPAT:
            continue
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for t in imported(mods, name, is_pkg, node):
                    if room(t) != room(name):
                        g.setdefault(room(name), set()).add(room(t))
    return g


def cycles(g: dict) -> list[list[str]]:
    """The cycles of a directed graph (one per strongly connected component of more than
    one node, as a path that closes), by Tarjan's algorithm."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(g.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(set(g) | {w for ws in g.values() for w in ws}):
        if v not in index:
            visit(v)
    return out


def local_imports(mods: dict) -> list[str]:
    """``module:line function -> imported`` for every harness import inside a function."""
    out = []
    for name, (_, tree, is_pkg) in mods.items():
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for node in ast.walk(fn):
                    if isinstance(node, (ast.Import, ast.ImportFrom)):
                        for t in imported(mods, name, is_pkg, node):
                            out.append(f"{name}:{node.lineno} {fn.name} -> {t}")
    return sorted(set(out))


def prints_or_parses(mods: dict, allowed: str) -> list[str]:
    """argparse imports, print() calls and writes to sys.stdout/stderr outside the package
    ``allowed``."""
    out = []
    for name, (_, tree, _) in mods.items():
        if name == allowed or name.startswith(allowed + "."):
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Import) and any(a.name == "argparse" for a in node.names):
                out.append(f"{name}:{node.lineno}: imports argparse")
            elif isinstance(node, ast.ImportFrom) and node.module == "argparse":
                out.append(f"{name}:{node.lineno}: imports from argparse")
            elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "print":
                out.append(f"{name}:{node.lineno}: print()")
            elif (isinstance(node, ast.Attribute) and node.attr == "write" and isinstance(node.value, ast.Attribute)
                  and node.value.attr in ("stdout", "stderr")):
                out.append(f"{name}:{node.lineno}: writes to sys.{node.value.attr}")
    return out


def _defined_private(tree) -> set[str]:
    """The private names a module defines: functions, classes, assignments, attributes set."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out.add(node.name)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            out.add(node.id)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            out.add(node.attr)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out.add(node.target.id)
    return {n for n in out if n.startswith("_") and not n.startswith("__")}


def private_uses(mods: dict) -> list[str]:
    """Uses of another module's private names: ``from m import _x``, ``m._x`` of an imported
    harness module, ``obj._x`` where ``_x`` is defined by another harness module only; and
    any import of a compatibility module."""
    defined = {name: _defined_private(tree) for name, (_, tree, _) in mods.items()}
    everywhere = set().union(*defined.values()) if defined else set()
    out = []
    for name, (_, tree, is_pkg) in mods.items():
        aliases = {}
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                targets = imported(mods, name, is_pkg, node)
                for t in targets:
                    if t in COMPAT and name not in COMPAT:
                        out.append(f"{name}:{node.lineno}: imports the compatibility module {t}")
                if isinstance(node, ast.ImportFrom) and targets:
                    for a in node.names:
                        if a.name.startswith("_") and not a.name.startswith("__"):
                            out.append(f"{name}:{node.lineno}: imports {a.name} from {targets[0]}")
                        if f"{targets[0]}.{a.name}" in mods or targets[0] in mods:
                            aliases[a.asname or a.name] = True
                elif isinstance(node, ast.Import):
                    for a in node.names:
                        if a.name in mods:
                            aliases[a.asname or a.name.split(".")[0]] = True
        own = defined[name]
        for node in ast.walk(tree):
            if not (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")):
                continue
            if node.attr in STDLIB_PRIVATE:
                continue
            base = node.value
            if isinstance(base, ast.Name) and base.id in ("self", "cls"):
                continue
            if isinstance(base, ast.Name) and base.id in aliases:
                out.append(f"{name}:{node.lineno}: uses {base.id}.{node.attr}")
            elif node.attr in everywhere and node.attr not in own:
                out.append(f"{name}:{node.lineno}: uses .{node.attr}, private to another module")
    return out


def long_functions(mods: dict) -> list[str]:
    """Functions over :data:`MAX_LINES` lines whose docstring does not say why."""
    out = []
    for name, (_, tree, _) in mods.items():
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = fn.end_lineno - fn.lineno + 1
                if n > MAX_LINES and LONG_REASON not in (ast.get_docstring(fn) or ""):
                    out.append(f"{name}:{fn.lineno} {fn.name}: {n} lines")
    return out


# --------------------------------------------------------------------------- on the harness
MODS = sources()


def test_the_rooms_import_each_other_without_a_cycle():
    g = room_graph(MODS)
    assert "commands" in g and "fmu" in g["commands"]  # the graph is the real one
    assert cycles(g) == []
    # nothing but the entry points and the compatibility re-exports imports the commands
    assert [r for r, ws in g.items() if "commands" in ws] == []


def test_few_function_local_imports_of_harness_modules():
    found = local_imports(MODS)
    assert len(found) <= MAX_LOCAL_IMPORTS, "\n".join(found)


def test_only_the_commands_parse_arguments_and_print():
    assert prints_or_parses(MODS, "tvharness.commands") == []
    # the commands do parse and print (the check sees them)
    assert prints_or_parses(MODS, "tvharness.nothing")


def test_no_module_uses_private_names_of_another():
    assert private_uses(MODS) == []


def test_no_long_function_without_a_reason():
    assert long_functions(MODS) == []


def test_compatibility_modules_only_re_export():
    for name in COMPAT:
        _, tree, _ = MODS[name]
        body = [n for n in tree.body if not (isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant))]
        assert body and all(isinstance(n, ast.ImportFrom) for n in body), name


# --------------------------------------------------------------------------- the checks can fail
def _package(tmp_path, files: dict) -> dict:
    root = tmp_path / "pkg"
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return sources(root, "pkg")


def test_the_checks_find_what_breaks_the_rules(tmp_path):
    mods = _package(tmp_path, {
        "__init__.py": "",
        "a.py": "from .b import helper\n\ndef f():\n    from . import c\n    print('x')\n    return c._hidden\n",
        "b.py": "import argparse\nfrom .a import f\n\ndef helper():\n    return 1\n",
        "c.py": "from .d import _secret\n_hidden = 1\n\ndef g(o):\n    return o._state\n\n"
                "def long():\n" + "    x = 1\n" * 90,
        "d.py": "_secret = 2\n\nclass K:\n    def __init__(self):\n        self._state = 0\n",
        "sub/__init__.py": "from ..a import f\n",
    })
    assert cycles(room_graph(mods)) == [["a", "b"]]
    assert local_imports(mods) == ["pkg.a:4 f -> pkg.c"]
    assert prints_or_parses(mods, "pkg.sub") == ["pkg.a:5: print()", "pkg.b:1: imports argparse"]
    found = private_uses(mods)
    assert any("uses c._hidden" in x for x in found)
    assert any("imports _secret from pkg.d" in x for x in found)
    assert any("uses ._state, private to another module" in x for x in found)
    assert long_functions(mods) == ["pkg.c:7 long: 91 lines"]
