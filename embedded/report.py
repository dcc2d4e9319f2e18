"""report.py - size and stack tables of the Cortex-M4F builds: link maps, -fstack-usage, -fcallgraph-info, QEMU.

    python embedded/report.py build/embedded

Size: from the link maps of the minimal programs (embedded/size_main.c, linked
with --gc-sections), the sections kept from each generated object: .text
(code and .rodata, as arm-none-eabi-size counts it), .data and .bss. The
start-up code, the program itself and libc are left out; libm and libgcc
(newlib's maths and GCC's soft-float double routines) are shown apart.

Stack: each function's frame from the .su files of -fstack-usage; then, for
the public entry points, the deepest path through the generated code's call
graph (-fcallgraph-info=su; library callees count 0 there) beside the high-
water mark measured under QEMU by check.c, which includes libm and libgcc.
"""
from __future__ import annotations

import re
import sys
from collections import defaultdict
from pathlib import Path

BUILDS = {"double": "rpdr", "float": "rpdr", "delta-float": "delta"}   # build directory: its mechanism
SMALL_FRAME = 8   # bytes: frames up to this are summarised in one line
PARTS = ("model", "controller", "plant")
PROGRAMS = (("controller", "size_controller.map"), ("controller+plant", "size_controller_plant.map"))
ENTRY = ("sigma", "model", "controller_init", "controller_step", "plant_init", "plant_step")


def objects(build: str) -> list[str]:
    return [f"{BUILDS[build]}_{p}.o" for p in PARTS]

_INPUT = re.compile(r"^ (\S+)?\s+0x([0-9a-fA-F]+)\s+0x([0-9a-fA-F]+)\s+(\S.*)$")
_NAME_ONLY = re.compile(r"^ (\S+)$")


def _kind(section: str) -> str | None:
    if section.startswith((".text", ".rodata", ".ARM.extab", ".ARM.exidx")):
        return "text"
    if section.startswith(".data"):
        return "data"
    if section.startswith((".bss", "COMMON")):
        return "bss"
    return None


def _owner(path: str) -> str:
    """rpdr_model.o for an object, libm.a for an archive member, else the file's name."""
    m = re.match(r"(.*?)(?:\((.*)\))?$", path.strip())
    assert m
    return Path(m.group(1)).name


def map_sizes(path: Path) -> dict[str, dict[str, int]]:
    """{owner: {"text", "data", "bss": bytes}} of the input sections kept in a GNU ld map."""
    sizes: dict[str, dict[str, int]] = defaultdict(lambda: {"text": 0, "data": 0, "bss": 0})
    lines = path.read_text().splitlines()
    try:
        start = lines.index("Linker script and memory map")
    except ValueError:
        raise SystemExit(f"report.py: {path} is not a GNU ld map") from None
    pending = None
    for line in lines[start:]:
        m = _INPUT.match(line)
        if m:
            section = m.group(1) or pending
            pending = None
            if section is None or section == "*fill*":
                continue
            kind = _kind(section)
            if kind:
                sizes[_owner(m.group(4))][kind] += int(m.group(3), 16)
            continue
        m = _NAME_ONLY.match(line)
        pending = m.group(1) if m else None
    return sizes


def size_table(out: Path) -> list[str]:
    rows = []
    head = (f"{'build':<7} {'program':<17} {'object':<18} {'.text':>7} {'.data':>6} {'.bss':>6}"
            f"   | {'libm .text':>10} {'libgcc .text':>12}")
    rows.append("size: generated code on Cortex-M4F, bytes kept by --gc-sections in a minimal program "
                "(libc, start-up and the program left out; libm and libgcc shown apart)")
    rows.append(head)
    rows.append("-" * len(head))
    for build in BUILDS:
        for program, mapname in PROGRAMS:
            sizes = map_sizes(out / build / mapname)
            total = {"text": 0, "data": 0, "bss": 0}
            objs = [o for o in objects(build) if o in sizes]
            for obj in objs:
                s = sizes[obj]
                rows.append(f"{build:<7} {program:<17} {obj:<18} {s['text']:>7} {s['data']:>6} {s['bss']:>6}   |")
                for k in total:
                    total[k] += s[k]
            lm, lg = sizes.get("libm.a", {}).get("text", 0), sizes.get("libgcc.a", {}).get("text", 0)
            rows.append(f"{build:<7} {program:<17} {'total generated':<18} {total['text']:>7} {total['data']:>6} "
                        f"{total['bss']:>6}   | {lm:>10} {lg:>12}")
        rows.append("")
    return rows


_SU = re.compile(r"^(.*):(\d+):(\d+):(\S+)\t(\d+)\t(\S+)$")


def stack_usage(out: Path, build: str) -> dict[tuple[str, str], tuple[int, str]]:
    """{(file, function): (bytes, qualifier)} from the .su files of a build's generated objects."""
    usage = {}
    for obj in objects(build):
        su = out / build / obj.replace(".o", ".su")
        for line in su.read_text().splitlines():
            m = _SU.match(line)
            if m:
                usage[(Path(m.group(1)).name, m.group(4))] = (int(m.group(5)), m.group(6))
    return usage


def stack_table(out: Path) -> list[str]:
    per = {b: stack_usage(out, b) for b in BUILDS}
    keys = sorted(set().union(*per.values()),
                  key=lambda k: (-max(per[b].get(k, (0, ""))[0] for b in BUILDS), k[1]))
    rows = ["stack: frame of each function (-fstack-usage; own frame, callees not included), bytes, largest first"]
    head = f"{'function':<38} {'file':<20} " + " ".join(f"{b:>11}" for b in BUILDS) + "  qualifier"
    rows.append(head)
    rows.append("-" * len(head))
    small = []
    for k in keys:
        if max(per[b].get(k, (0, ""))[0] for b in BUILDS) <= SMALL_FRAME:
            small.append(k[1])
            continue
        cells = [str(per[b][k][0]) if k in per[b] else "-" for b in BUILDS]
        quals = sorted({per[b][k][1] for b in BUILDS if k in per[b]})
        rows.append(f"{k[1]:<38} {k[0]:<20} " + " ".join(f"{c:>11}" for c in cells) + f"  {','.join(quals)}")
    if small:
        kernels = tuple(f"{m}_k_" for m in set(BUILDS.values()))
        shown = ", ".join(sorted({n for n in small if not n.startswith(kernels)}))
        rows.append(f"... and {len(small)} functions of at most {SMALL_FRAME} bytes in every build: {shown}, "
                    f"and CasADi's <m>_k_* entry points and accessors (all in build/embedded/*/*.su)")
    dynamic = sorted({f"{k[1]} ({b})" for b in BUILDS for k, (_, q) in per[b].items() if q != "static"})
    rows.append("every frame is static (fixed size)" if not dynamic else f"not static: {', '.join(dynamic)}")
    return rows


_NODE = re.compile(r'^node: \{ title: "([^"]+)" label: "([^"]*)"(.*)\}$')
_EDGE = re.compile(r'^edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')


def call_graph(out: Path, build: str) -> tuple[dict[str, int], dict[str, set[str]], dict[str, str]]:
    """(frame bytes of each defined function, its callees, display name) from the .ci files of a build."""
    frame: dict[str, int] = {}
    calls: dict[str, set[str]] = defaultdict(set)
    names: dict[str, str] = {}
    for obj in objects(build):
        for line in (out / build / obj.replace(".o", ".ci")).read_text().splitlines():
            m = _NODE.match(line)
            if m:
                names.setdefault(m.group(1), m.group(2).split("\\n")[0])
                b = re.search(r"\\n(\d+) bytes \((\w+)", m.group(2))
                if b:
                    frame[m.group(1)] = int(b.group(1))
                continue
            m = _EDGE.match(line)
            if m:
                calls[m.group(1)].add(m.group(2))
    return frame, calls, names


def worst_path(fn: str, frame: dict[str, int], calls: dict[str, set[str]], names: dict[str, str],
               seen: tuple[str, ...] = ()) -> tuple[int, list[str], set[str]]:
    """(bytes, deepest path, library functions reached) below fn; library callees count 0."""
    if fn in seen:
        raise SystemExit(f"report.py: recursion through {fn}")
    if fn not in frame:
        return 0, [], {names.get(fn, fn)}
    best, path, libs = 0, [], set()
    for callee in sorted(calls.get(fn, ())):
        b, p, lib = worst_path(callee, frame, calls, names, seen + (fn,))
        libs |= lib
        if b > best or not path:
            best, path = b, p if callee in frame else []
    return frame[fn] + best, [names.get(fn, fn)] + path, libs


def measured(out: Path, build: str) -> dict[str, int]:
    path = out / build / "check.out"
    if not path.is_file():
        return {}
    found = {}
    for line in path.read_text().splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0] == "stack-measured":
            found[parts[1]] = int(parts[2])
    return found


def entry_table(out: Path) -> list[str]:
    rows = ["stack: worst case of the public entry points, bytes: static = deepest path through the generated code "
            "(-fcallgraph-info; libm/libgcc calls count 0),",
            "       measured = high-water mark under QEMU (libm and the soft-float routines included)"]
    for mech in dict.fromkeys(BUILDS.values()):
        builds = [b for b, m in BUILDS.items() if m == mech]
        head = (f"{'entry point':<24} " + " ".join(f"{b + ' static':>18} {'measured':>9}" for b in builds)
                + f"  deepest path ({builds[-1]})")
        rows += ["", head, "-" * len(head)]
        graphs = {b: call_graph(out, b) for b in builds}
        meas = {b: measured(out, b) for b in builds}
        for fn in (f"{mech}_{e}" for e in ENTRY):
            cells = []
            path: list[str] = []
            for b in builds:
                total, p, _ = worst_path(fn, *graphs[b])
                cells.append(f"{total:>18} {str(meas[b].get(fn, '-')):>9}")
                path = p
            rows.append(f"{fn:<24} " + " ".join(cells) + f"  {' > '.join(path)}")
    return rows


def main() -> None:
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "build/embedded")
    print("\n".join(size_table(out)))
    print("\n".join(entry_table(out)))
    print()
    print("\n".join(stack_table(out)))


if __name__ == "__main__":
    main()
