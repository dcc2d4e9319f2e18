"""test_generated_text.py - issue 12 §3-§4: templates without algorithms, a thin binding, headers true of their build.

What is checked here is the shape and the truth of the generated text: that no
template branches on the path of sigma, that the generated binding carries only
per-mechanism data (the generic work is codegen.runtime.ctypes_binding), that the
binding's ctypes layout is the C compiler's for every struct of every built-in,
and that each header states only what holds for its mechanism and real type.
"""
from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

TEMPLATES = ROOT / "templates"
GENERATED = ROOT / "generated"
BUILT_INS = ("rpdr", "fourbar", "slidercrank", "rrr3", "delta", "stewart")
STRUCTS = {"controller_config": "ControllerConfig", "controller": "Controller", "plant_config": "PlantConfig",
           "plant": "Plant", "simulation": "Simulation"}


def _binding(name: str, root: Path = GENERATED):
    from codegen.runtime.binding import binding_module
    return binding_module(name, root)


@pytest.fixture(scope="module")
def float_generated(tmp_path_factory) -> Path:
    """Every built-in generated with --real float (a tree of its own)."""
    out = tmp_path_factory.mktemp("float") / "gen"
    subprocess.run([sys.executable, "-m", "codegen.cli", "generate", "--quiet", "--real", "float",
                    "--output-dir", str(out)], cwd=ROOT, check=True)
    return out


# ---- templates hold no algorithms ---------------------------------------------------------------------

def test_no_template_branches_on_the_path_of_sigma():
    """The closed-form and Newton paths are separate templates: no {% if %} names the path (or a proxy of it)."""
    branch = re.compile(r"{%-?\s*(?:el)?if\b[^%]*\b(newton|closed|sigma_path|sigma_kind|warm_start)\b")
    offenders = [f"{p.name}:{i}" for p in sorted(TEMPLATES.glob("*.j2"))
                 for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1) if branch.search(line)]
    assert offenders == []


def test_each_path_of_sigma_has_its_own_templates_and_none_holds_the_other():
    for stem in ("model", "controller", "plant"):
        assert (TEMPLATES / f"{stem}_closed.c.j2").is_file() and (TEMPLATES / f"{stem}_newton.c.j2").is_file()
    closed, newton = ((TEMPLATES / f"model_{p}.c.j2").read_text(encoding="utf-8") for p in ("closed", "newton"))
    base = (TEMPLATES / "_model.c.j2").read_text(encoding="utf-8")
    assert "__newton" in newton and "__lu_solve" in newton          # the Newton solve lives in its template
    assert "atan2" in closed and "__verdict" in closed              # the circle intersection's checks in its own
    for text in (closed, base):
        assert "__newton" not in text and "__lu_solve" not in text
    for text in (newton, base):
        assert "atan2" not in text and "__verdict" not in text


@pytest.mark.parametrize("name, path", [("rpdr", "closed"), ("fourbar", "closed"), ("slidercrank", "closed"),
                                        ("rrr3", "newton"), ("stewart", "newton")])
def test_the_context_picks_the_path_the_derivation_chose(name, path):
    """rrr3's sigma has no closed form (three loops on one platform): its C is the Newton one; the others' closed."""
    model = (GENERATED / name / f"{name}_model.c").read_text(encoding="utf-8")
    controller = (GENERATED / name / f"{name}_controller.c").read_text(encoding="utf-8")
    assert ("__newton_at(" in model) == (path == "newton")
    assert (f"{name}_gravity_from(" in controller) == (path == "newton")    # the warm-started full gravity


# ---- a thin generated binding ------------------------------------------------------------------------

@pytest.mark.parametrize("name", BUILT_INS)
def test_generated_binding_holds_data_and_no_generic_code(name):
    """Each <m>_binding.py is names, sizes, field lists and tables; the work is done once in the runtime."""
    text = (GENERATED / name / f"{name}_binding.py").read_text(encoding="utf-8")
    defs = re.findall(r"^\s*def (\w+)", text, flags=re.M)
    assert defs == ["status_text"], defs                    # a one-line delegation, kept for its callers
    assert "CDLL" not in text and "argtypes" not in text and "np.zeros" not in text
    # it was 478 lines before issue 12; issue 25's regressor added its column names and its batch
    assert len(text.splitlines()) < 202


def test_the_bindings_differ_only_in_their_data():
    """With names and numbers blanked, the generated bindings of the four built-ins are the same text, except for
    the controller's warm start of an iterative sigma (rrr3's one field more)."""
    def blank(name: str) -> list[str]:
        text = (GENERATED / name / f"{name}_binding.py").read_text(encoding="utf-8")
        text = re.sub(r"\b\d+(\.\d*)?(e-?\d+)?\b", "#", text.replace(name, "M"))
        return [line for line in text.splitlines()
                if not line.startswith(("# Generated", "MECHANISM_DIGEST", "COORDINATES", "INDEPENDENT",
                                        "REGRESSOR_COLUMNS", "PASSIVE", '    "'))]
    rpdr = blank("rpdr")
    assert blank("fourbar") == rpdr and blank("slidercrank") == rpdr
    extra = [line for line in blank("rrr3") if line not in rpdr]
    assert extra == ['        ("qp", C_REAL * N_FULL),'] or extra == []


def test_the_runtime_imports_no_derivation_or_emission(tmp_path):
    """Loading a binding and its library pulls in neither SymPy, CasADi, nor codegen.derive / codegen.emit."""
    code = ("import sys\n"
            "from codegen.pipeline import library_for\n"
            "from codegen.spec.mechanism import load\n"
            "lib = library_for(load('rpdr'))\n"
            "assert lib.binding.ControllerConfig is sys.modules[type(lib).__module__].ControllerConfig\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('sympy', 'casadi')\n"
            "             or m.startswith(('codegen.derive', 'codegen.emit')))\n"
            "print(bad)\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_a_binding_for_another_runtime_interface_is_refused(tmp_path):
    """A generated binding whose API number is not the runtime's is refused by name, before any C is loaded."""
    shutil.copytree(GENERATED / "rpdr", tmp_path / "rpdr")
    path = tmp_path / "rpdr" / "rpdr_binding.py"
    text = path.read_text(encoding="utf-8")
    assert re.search(r"^API = \d+", text, flags=re.M)
    path.write_text(re.sub(r"^API = \d+", "API = 999", text, flags=re.M), encoding="utf-8")
    module = _binding("rpdr", tmp_path)
    with pytest.raises(ImportError, match=r"binding interface 999.*regenerate"):
        module.Library(tmp_path / "no-such-library.so")


# ---- one layout for the header and the binding ------------------------------------------------------

def _layout_program(name: str, binding) -> str:
    """C that prints sizeof and every member's offsetof of the five structs, in the binding's field order."""
    lines = ["#include <stddef.h>", "#include <stdio.h>", f'#include "{name}.h"', "int main(void)", "{"]
    for key, cls in STRUCTS.items():
        ctype = f"{name}_{key}"
        lines.append(f'    printf("{cls} %lu\\n", (unsigned long)sizeof({ctype}));')
        for field, _ in getattr(binding, cls)._fields_:
            lines.append(f'    printf("{cls}.{field} %lu\\n", (unsigned long)offsetof({ctype}, {field}));')
    return "\n".join(lines + ["    return 0;", "}", ""])


def _python_layout(binding) -> list[str]:
    out = []
    for cls in STRUCTS.values():
        struct = getattr(binding, cls)
        out.append(f"{cls} {ctypes.sizeof(struct)}")
        out += [f"{cls}.{field} {getattr(struct, field).offset}" for field, _ in struct._fields_]
    return out


@pytest.mark.parametrize("real", ["double", "float"])
@pytest.mark.parametrize("name", BUILT_INS)
def test_binding_layout_is_the_compilers(name, real, float_generated, tmp_path):
    """Every struct's size and every member's offset, as the C compiler lays the header out, is the binding's."""
    root = GENERATED if real == "double" else float_generated
    binding = _binding(name, root)
    (tmp_path / "layout.c").write_text(_layout_program(name, binding), encoding="utf-8")
    exe = tmp_path / "layout"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", f"-I{root / name}",
                    "-o", str(exe), str(tmp_path / "layout.c")], check=True)
    c_side = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split("\n")[:-1]
    assert c_side == _python_layout(binding)


# ---- headers say what is true of their mechanism and build ----------------------------------------

@pytest.mark.parametrize("real", ["double", "float"])
@pytest.mark.parametrize("name", BUILT_INS)
def test_header_counts_its_own_controller(name, real, float_generated):
    """The header's size statement is this controller's member count, by type (no other mechanism's bytes)."""
    root = GENERATED if real == "double" else float_generated
    header = (root / name / f"{name}.h").read_text(encoding="utf-8")
    if name != "rpdr":
        assert "RPDR" not in header and "rpdr" not in header
    said = re.search(r"stays small\s*\n \* \((\d+) (\w+)s, (\d+) ints and (\d+) unsigned chars, before padding\)",
                     header)
    assert said, "the controller's size statement is missing"
    controller = _binding(name, root).Controller
    count = {"real": 0, "int": 0, "uchar": 0}
    for _, t in controller._fields_:
        base, length = (t._type_, t._length_) if issubclass(t, ctypes.Array) else (t, 1)
        kind = {ctypes.c_int: "int", ctypes.c_ubyte: "uchar"}.get(base, "real")
        count[kind] += length
    assert said.group(2) == real
    assert (int(said.group(1)), int(said.group(3)), int(said.group(4))) == (count["real"], count["int"],
                                                                             count["uchar"])


@pytest.mark.parametrize("name", BUILT_INS)
def test_float_header_gives_float_tolerances_and_no_double(name, float_generated):
    """The float build's header: PIVOT_MIN and the divisibility tolerance of float, and no word `double`."""
    from codegen.spec.contract import PIVOT_MIN
    header = (float_generated / name / f"{name}.h").read_text(encoding="utf-8")
    pivot = re.search(rf"#define {name.upper()}_PIVOT_MIN (\S+)f\b", header)
    assert pivot and float(pivot.group(1)) == PIVOT_MIN["float"]
    assert "step must divide the period within 1e-5 relative" in header
    assert re.search(r"\bdoubles?\b", header) is None
    double_header = (GENERATED / name / f"{name}.h").read_text(encoding="utf-8")
    assert "step must divide the period within 1e-9 relative" in double_header
    assert re.search(r"\bfloats?\b", double_header) is None


def test_no_casadi_header_is_generated_or_included():
    """<m>_casadi.h was written for every mechanism and included by nothing: it is gone, and nothing expects it."""
    assert sorted(GENERATED.glob("*/*_casadi.h")) == []
    for m in BUILT_INS:
        assert (GENERATED / m / f"{m}_casadi.inc").is_file()
    sources = [p for d in ("templates", "tests/c", "embedded", "bench") for p in (ROOT / d).rglob("*")
               if p.suffix in (".c", ".h", ".j2", ".py", ".mk")] + [ROOT / "Makefile"]
    for p in sources:
        assert "_casadi.h" not in p.read_text(encoding="utf-8", errors="replace"), p
