"""test_layering.py - imports flow one way, no module uses another's private names, files stay short (issue 12, §3).

Read from the source (the AST), lazy imports inside functions included:
spec <- derive <- emit; spec/files <- runtime; the pipeline above the runtime;
the analyses (certification, identification, mjcf, sweep, figures) above the pipeline;
the API above them, and the CLI on top. Nothing below the CLI imports it.
"""
from __future__ import annotations

import ast
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "codegen"
MAX_LINES = 500
# What each layer must never import (a prefix of the imported module's name, below `codegen.`).
# The analyses (certification, identification, mjcf, sweep, figures) sit above the pipeline and below the API,
# which is their facade; the CLI is on top of everything.
ANALYSES = ("certification", "identification", "mjcf", "sweep", "figures")
FORBIDDEN = {
    "spec": ("derive", "emit", "files", "runtime", "pipeline", "api", *ANALYSES, "cli"),
    "files": ("derive", "emit", "runtime", "pipeline", "api", *ANALYSES, "cli"),
    "derive": ("emit", "files", "runtime", "pipeline", "api", *ANALYSES, "cli"),
    "emit": ("runtime", "pipeline", "api", *ANALYSES, "cli"),
    "runtime": ("derive", "emit", "pipeline", "api", *ANALYSES, "cli"),
    "pipeline": (*ANALYSES, "api", "cli"),
    "certification": ("identification", "mjcf", "sweep", "figures", "api", "cli"),
    "identification": ("certification", "mjcf", "sweep", "figures", "api", "cli"),
    "mjcf": ("certification", "identification", "sweep", "figures", "api", "cli"),
    "sweep": ("identification", "mjcf", "figures", "api", "cli"),
    "figures": ("mjcf", "api", "cli"),
    "api": ("cli",),
}


def modules() -> dict[str, Path]:
    out = {}
    for p in sorted(PACKAGE.rglob("*.py")):
        parts = p.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = p
    return out


def imports(name: str, path: Path) -> list[tuple[int, str, tuple[str, ...]]]:
    """(line, imported module, names taken from it) of every codegen import in the file, lazy ones too."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name, ()) for a in node.names if a.name.split(".")[0] == "codegen"]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
                base = ".".join(pkg[:len(pkg) - node.level + 1] + ([base] if base else []))
            if base.split(".")[0] == "codegen":
                out.append((node.lineno, base, tuple(a.name for a in node.names)))
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "import_module" and node.args
              and isinstance(node.args[0], ast.Constant) and str(node.args[0].value).startswith("codegen")):
            out.append((node.lineno, node.args[0].value, ()))
    return out


def layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_imports_flow_one_way():
    mods = modules()
    bad = []
    for name, path in mods.items():
        for line, target, names in imports(name, path):
            targets = [target] + [f"{target}.{n}" for n in names if f"{target}.{n}" in mods]
            for t in targets:
                if layer(t) in FORBIDDEN.get(layer(name), ()) and layer(t) != layer(name):
                    bad.append(f"{path.relative_to(ROOT)}:{line}: {name} imports {t}")
    assert not bad, "\n".join(bad)


def in_cli(module: str) -> bool:
    """Whether `module` is the CLI package or one of its modules."""
    return module == "codegen.cli" or module.startswith("codegen.cli.")


def test_nothing_below_the_cli_imports_it():
    bad = [f"{p.relative_to(ROOT)}:{line}" for name, p in modules().items() if not in_cli(name)
           for line, target, names in imports(name, p)
           if in_cli(target) or (target == "codegen" and "cli" in names)]
    assert not bad, bad


def test_no_module_uses_another_modules_private_names():
    """No `from codegen.x import _name`, and no `x._name` where x is an imported codegen module."""
    mods = modules()
    bad = []
    for name, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        aliases = set()
        for line, target, names in imports(name, path):
            bad += [f"{path.relative_to(ROOT)}:{line}: imports {target}.{n}" for n in names
                    if n.startswith("_") and not n.startswith("__")]
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                aliases |= {a.asname or a.name for a in node.names}
            elif isinstance(node, ast.Import):
                aliases |= {(a.asname or a.name).split(".")[0] for a in node.names}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and node.attr.startswith("_") and not node.attr.startswith("__")):
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno}: {node.value.id}.{node.attr}")
    assert not bad, "\n".join(bad)


def test_the_runtime_never_reaches_the_derivation():
    """Loading the runtime (simulate, the rt-loop, the binding) imports neither SymPy nor CasADi."""
    code = ("import sys; import codegen.runtime.rt_loop, codegen.runtime.simulate, codegen.runtime.binding, "
            "codegen.pipeline; bad = [m for m in ('sympy', 'casadi', 'codegen.derive', 'codegen.emit') "
            "if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)")
    import sys
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr


def tracked(prefixes: tuple[str, ...]) -> list[Path]:
    out = subprocess.run(["git", "ls-files", "--", *prefixes], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip("not a git checkout")
    return [ROOT / line for line in out.stdout.splitlines() if line]


def test_code_files_stay_under_500_lines():
    """The package, the benchmark and the rt-loop's templates (the tests and other templates are checked
    where they are split)."""
    files = tracked(("codegen", "bench", "templates/rt_loop.c.j2", "templates/_rt_config.c.j2"))
    assert files
    long = {str(p.relative_to(ROOT)): n for p in files
            if p.suffix in (".py", ".c", ".h", ".j2") and (n := len(p.read_text(encoding="utf-8").splitlines())) >= MAX_LINES}
    assert not long, long


def test_every_text_file_stays_under_500_lines():
    """Every tracked text file (the tests, tests/c, templates, docs, ...) is under 500 lines; generated/ and
    tests/data/ are written by tools and excepted."""
    long = {}
    for p in tracked((".",)):
        rel = p.relative_to(ROOT).as_posix()
        if rel.startswith(("generated/", "tests/data/")) or not p.is_file():
            continue
        try:
            n = len(p.read_text(encoding="utf-8").splitlines())
        except UnicodeDecodeError:
            continue                                    # a binary file has no lines to count
        if n >= MAX_LINES:
            long[rel] = n
    assert not long, long


@pytest.mark.parametrize("name", sorted(modules()))
def test_each_module_says_in_its_first_line_what_it_is_for(name):
    path = modules()[name]
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))
    first = (doc or "").splitlines()[0] if doc else ""
    stem = path.parent.name if path.name == "__init__.py" else path.stem
    assert first.startswith((f"{stem} - ", f"{stem}.py - ")) and len(first) > len(stem) + 20, \
        f"{path.relative_to(ROOT)}: first line {first!r} does not say what the module is for"


def graph() -> dict[str, set[str]]:
    """module -> the codegen modules it imports (lazy ones included)."""
    mods = modules()
    return {name: {t for _, target, names in imports(name, path)
                   for t in ([f"{target}.{n}" for n in names if f"{target}.{n}" in mods] or [target])} - {name}
            for name, path in mods.items()}


def circles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of `edges` with more than one module (Tarjan's, iteratively):
    each is a set of modules every one of which imports every other, directly or not."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, targets = work[-1]
            step = next((t for t in targets if t in edges), None)
            if step is not None:
                if step not in index:
                    index[step] = low[step] = len(index)
                    stack.append(step)
                    on_stack.add(step)
                    work.append((step, iter(sorted(edges[step]))))
                elif step in on_stack:
                    low[node] = min(low[node], index[step])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    top = stack.pop()
                    on_stack.discard(top)
                    component.append(top)
                    if top == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_circles_finds_a_circle_and_only_one():
    """The check itself: a -> b -> c -> a is one circle, d (importing into it) and e are outside it."""
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a", "e"}, "e": set(), "f": {"f"}}
    assert circles(edges) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set()}) == []
    assert shortest_loop(edges, {"a", "b", "c"}, "b") == ["b", "c", "a", "b"]


def test_no_import_circle():
    """No two codegen modules import each other, directly or through others (lazy imports inside
    functions count: a circle is a circle whether Python meets it at import time or later)."""
    edges = graph()
    found = circles(edges)
    # each circle's modules, then the shortest loop of imports through each of them: the import to cut
    shown = sorted({" -> ".join(shortest_loop(edges, set(c), m)) for c in found for m in c})
    assert not found, ("import circles:\n" + "\n".join(" <-> ".join(c) for c in found)
                       + "\nshortest loops:\n" + "\n".join(shown))


def shortest_loop(edges: dict[str, set[str]], within: set[str], start: str) -> list[str]:
    """The shortest chain of imports from `start` back to it inside `within` (breadth first)."""
    parent: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for node in frontier:
            for t in sorted(edges[node] & within):
                if t == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(parent[path[-1]])
                    return [start, *reversed(path[:-1]), start] if node != start else [start, start]
                if t not in parent:
                    parent[t] = node
                    nxt.append(t)
        frontier = nxt
    return [start]


if __name__ == "__main__":       # print the import graph: `python tests/test_layering.py`
    for mod, targets in sorted(graph().items()):
        print(f"{mod:34s} -> {', '.join(sorted(t.removeprefix('codegen.') for t in targets)) or '-'}")


MAX_MODULES = 12       # issue 22: no folder of codegen/ with more than 12 modules (__init__.py counted)


def test_no_folder_holds_more_than_12_modules():
    crowded = {str(d.relative_to(ROOT)): n for d in [PACKAGE, *PACKAGE.rglob("*/")]
               if d.is_dir() and d.name != "__pycache__" and (n := len(list(d.glob("*.py")))) > MAX_MODULES}
    assert not crowded, crowded


def drawn_modules() -> set[str]:
    """The modules docs/pipeline.md's layout drawing lists, as paths below codegen/ ("cli/common.py")."""
    text = (ROOT / "docs" / "pipeline.md").read_text(encoding="utf-8")
    block = text[text.index("```\ncodegen/\n") + 4:]
    block = block[:block.index("```")]
    out, folder, sub = set(), "", ""
    for line in block.splitlines()[1:]:
        indent = len(line) - len(line.lstrip(" "))
        word = line.strip().split(" ")[0] if line.strip() else ""
        if indent == 2 and word.endswith("/"):
            folder = word
        elif indent == 2 and word.endswith(".py"):
            folder = ""
            out.add(word)
        elif indent == 4 and word.endswith("/"):      # a subfolder (certification/maps3d/)
            sub = folder + word
        elif indent == 4 and word.endswith(".py"):
            out.add(folder + word)
        elif indent == 6 and word.endswith(".py"):
            out.add(sub + word)
    return out


def test_the_pipeline_drawing_lists_every_module():
    """docs/pipeline.md's drawing of codegen/ names each module in its folder, and no module that is gone."""
    actual = {p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob("*.py")
              if p.name != "__init__.py" and "__pycache__" not in p.parts}
    drawn = {m for m in drawn_modules() if not m.endswith("__init__.py")}
    assert not actual - drawn, f"modules missing from docs/pipeline.md's drawing: {sorted(actual - drawn)}"
    assert not drawn - actual, f"docs/pipeline.md draws modules that do not exist: {sorted(drawn - actual)}"
