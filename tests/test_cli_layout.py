"""test_cli_layout.py - the command line lives in codegen/cli/ alone (issue 22): the library parses no argument and
prints nothing, and `ccgen --help` lists exactly the commands of cli.COMMANDS."""
from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "codegen"
CLI = PACKAGE / "cli"


def library_modules() -> list[Path]:
    """Every module of the package outside codegen/cli/."""
    return [p for p in sorted(PACKAGE.rglob("*.py")) if CLI not in p.parents]


def _is_std_stream(node: ast.AST) -> bool:
    """`sys.stdout` or `sys.stderr`."""
    return (isinstance(node, ast.Attribute) and node.attr in ("stdout", "stderr")
            and isinstance(node.value, ast.Name) and node.value.id == "sys")


def printing_and_parsing(source: str, label: str) -> list[str]:
    """Where the source imports argparse, calls print(), or writes to sys.stdout or sys.stderr."""
    bad = []
    for node in ast.walk(ast.parse(source)):
        where = f"{label}:{getattr(node, 'lineno', 0)}"
        if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "argparse" for a in node.names):
            bad.append(f"{where}: import argparse")
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "argparse":
            bad.append(f"{where}: from argparse import")
        elif isinstance(node, ast.Call):
            f = node.func
            if isinstance(f, ast.Name) and f.id == "print":
                bad.append(f"{where}: print()")
            elif isinstance(f, ast.Attribute) and f.attr in ("write", "writelines") and _is_std_stream(f.value):
                bad.append(f"{where}: sys.{f.value.attr}.{f.attr}()")
    return bad


def test_the_check_finds_each_form():
    """The check itself reports each forbidden form (so that an empty report below means something)."""
    src = ("import argparse\nfrom argparse import Namespace\nimport sys\nprint('x')\n"
           "sys.stdout.write('x')\nsys.stderr.write('x')\nsys.stderr.writelines(['x'])\nsys.stdout.flush()\n")
    assert [b.split(": ", 1)[1] for b in printing_and_parsing(src, "probe")] == [
        "import argparse", "from argparse import", "print()", "sys.stdout.write()", "sys.stderr.write()",
        "sys.stderr.writelines()"]


def test_only_the_cli_parses_arguments_or_prints():
    """Outside codegen/cli/ no module imports argparse, calls print() or writes to sys.stdout or sys.stderr:
    progress and notes are a `progress`/`say` callable the caller passes, or text the function returns."""
    mods = library_modules()
    assert len(mods) > 50
    bad = [b for p in mods for b in printing_and_parsing(p.read_text(encoding="utf-8"), str(p.relative_to(ROOT)))]
    assert not bad, "\n".join(bad)


def help_commands() -> list[str]:
    """The subcommands `ccgen --help` lists, in its order (a fresh interpreter, a wide terminal)."""
    env = {**os.environ, "COLUMNS": "200"}
    r = subprocess.run([sys.executable, "-m", "codegen.cli", "--help"], capture_output=True, text=True, env=env,
                       timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    section = r.stdout.split("positional arguments:\n", 1)[1].split("\n\n", 1)[0]
    # "  COMMAND" then one line per command, indented 4 (a long name's help continues indented further)
    return [line.split()[0] for line in section.splitlines() if line.startswith("    ") and line[4] != " "]


def test_help_lists_exactly_the_commands():
    """A command module renamed or dropped from COMMANDS cannot silently lose its command: the help, the
    parser's choices and COMMANDS' names agree, and every command is registered from codegen/cli/."""
    from codegen import cli

    names = [name for name, _ in cli.COMMANDS]
    assert len(set(names)) == len(names) == 17      # excite: issue 25
    assert help_commands() == names
    sub = next(a for a in cli.parser()._actions if a.dest == "command")
    assert list(sub.choices) == names
    assert all(add.__module__.startswith("codegen.cli.") for _, add in cli.COMMANDS)
    assert {"import", "export"} == {n for n, add in cli.COMMANDS if add.__module__ == "codegen.cli.mjcf"}


def test_every_package_is_listed_in_pyproject():
    """Each folder of codegen/ with an __init__.py (codegen.cli among them) is in pyproject's packages, so the
    wheel ships it."""
    import tomllib
    packages = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in PACKAGE.rglob("__init__.py")
             if "generated" not in p.parts}
    assert "codegen.cli" in found and found <= packages, found - packages


def test_a_region_starting_with_a_minus_sign_parses():
    """`--region -15,45,...` (a negative first bound, as the Delta's boxes have) reaches the command as the
    list, as `--region=-15,45,...` does; other arguments are left alone."""
    from codegen import cli
    argv = ["certify", "exp.toml", "--region", "-15,45,-15,45,-15,45", "--json"]
    assert cli.attach_negative_lists(argv) == ["certify", "exp.toml", "--region=-15,45,-15,45,-15,45", "--json"]
    args = cli.parser().parse_args(cli.attach_negative_lists(argv))
    assert args.region == "-15,45,-15,45,-15,45" and args.json
    assert cli.attach_negative_lists(["certify", "--region", "10,20"]) == ["certify", "--region", "10,20"]
    assert cli.attach_negative_lists(["simulate", "-q", "-1"]) == ["simulate", "-q", "-1"]
    args = cli.parser().parse_args(cli.attach_negative_lists(["singularities", "delta", "--output", "s.json",
                                                              "--region", "-180,180,-180,180,-180,180"]))
    assert args.region == "-180,180,-180,180,-180,180"
