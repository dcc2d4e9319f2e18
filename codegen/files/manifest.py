"""manifest.py - the manifest of a generated tree: what it was generated from, and each file's SHA-256.

A tree is current for (mechanism, options) exactly when its manifest records the
mechanism's digest, those options and this ccgen version, and every file it lists
still has the recorded content.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

from codegen.version import __version__
from codegen.files.destinations import json_text
from codegen.spec.mechanism import Mechanism, Options, build_digest, digest

MANIFEST = "manifest.json"


def manifest(mech: Mechanism, options: Options, files: dict[str, str]) -> str:
    """The manifest text of a generated tree: what it was generated from, and each file's SHA-256."""
    return json_text({
        "ccgen": __version__,
        "mechanism": mech.name,
        "mechanism_digest": digest(mech),
        "options": {"assembly": options.assembly, "real": options.real},
        "build_digest": build_digest(mech, options),
        "files": {name: hashlib.sha256(text.encode("utf-8")).hexdigest() for name, text in sorted(files.items())},
    })


def staleness(mech: Mechanism, options: Options, generated: Path) -> str | None:
    """Why generated/<m> under `generated` is not the code of (mech, options, this ccgen), or None if it is."""
    folder = generated / mech.name
    try:
        record = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return f"{folder} has no {MANIFEST}"
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        return f"{folder / MANIFEST} is unreadable ({exc.__class__.__name__})"
    want = {"ccgen": __version__, "mechanism": mech.name, "mechanism_digest": digest(mech),
            "options": {"assembly": options.assembly, "real": options.real},
            "build_digest": build_digest(mech, options)}      # it also covers the binding interface
    for key, value in want.items():
        if not isinstance(record, dict) or record.get(key) != value:
            got = record.get(key) if isinstance(record, dict) else None
            return f"{folder} was generated with {key} {got!r}, not {value!r}"
    files = record.get("files")
    if not isinstance(files, dict) or not files:
        return f"{folder / MANIFEST} lists no files"
    for name, sha in files.items():
        try:
            data = (folder / name).read_bytes()
        except OSError:
            return f"{folder / name} is missing"
        if hashlib.sha256(data).hexdigest() != sha:
            return f"{folder / name} was changed after generation"
    return None
