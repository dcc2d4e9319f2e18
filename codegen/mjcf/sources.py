"""sources.py - the files MuJoCo reads for an MJCF model: the model, its <include>s and its asset files.

`ccgen import` checks its output against all of them (files/outputs.check_output),
so that `--output` cannot overwrite an included part or a mesh. Only names are
read here (ElementTree, no MuJoCo): a file that does not parse is left to MuJoCo's
own message, and its includes are then simply not listed.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

# asset elements with a `file`, and the <compiler> attribute naming their folder (assetdir applies to all)
_ASSET_DIRS = {"mesh": "meshdir", "hfield": "meshdir", "skin": "meshdir", "texture": "texturedir"}


def sources(model: Path | str) -> list[tuple[str, Path]]:
    """(label, path) of every file the model at `model` reads: itself, its <include>s (recursively, relative
    to the main model's folder, as MuJoCo resolves them) and its assets' files."""
    model = Path(model)
    root, found, pending, seen = model.parent, [("MODEL.xml", model)], [model], {model.resolve()}
    compiler: dict[str, str] = {}
    assets: list[tuple[str, str]] = []
    while pending:
        try:
            tree = ET.parse(pending.pop())
        except (OSError, ET.ParseError):
            continue
        for el in tree.iter():
            if el.tag == "compiler":
                compiler.update({k: v for k, v in el.attrib.items() if k.endswith("dir")})
            elif el.tag == "include" and "file" in el.attrib:
                p = root / el.attrib["file"]
                if p.resolve() not in seen:
                    seen.add(p.resolve())
                    found.append((f"<include> of {model.name}", p))
                    pending.append(p)
            elif el.tag in _ASSET_DIRS and "file" in el.attrib:
                assets.append((el.tag, el.attrib["file"]))
    for tag, name in assets:
        folder = compiler.get(_ASSET_DIRS[tag], compiler.get("assetdir", ""))
        found.append((f"<{tag}> of {model.name}", root / folder / name))
    return found
