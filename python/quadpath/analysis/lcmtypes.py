"""LCM types at run time: ``lcm-gen --python`` on .lcm files into a temporary folder, keyed by fingerprint.

quadpath's own types (``lcm_types/*.lcm``, package ``quadpath_msgs``) are found beside the package
(``quadpath/lcm_types`` when installed, ``<repo>/lcm_types`` in a checkout) or as an importable
``quadpath_msgs`` package; the user adds any other type with ``--lcm-types DIR`` (folders or files).
"""
from __future__ import annotations

import importlib
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from .errors import DecodeError

_PKG = Path(__file__).resolve().parent.parent


def quadpath_lcm_dirs() -> list[Path]:
    """Folders that may hold quadpath's own .lcm files, in order: $QUADPATH_LCM_TYPES (os.pathsep-separated),
    package data ``quadpath/lcm_types``, the installed ``quadpath_msgs`` package (the build copies the
    sources beside the generated code), a source checkout's ``lcm_types/``."""
    dirs = [Path(d) for d in os.environ.get("QUADPATH_LCM_TYPES", "").split(os.pathsep) if d]
    dirs.append(_PKG / "lcm_types")
    try:
        spec = importlib.util.find_spec("quadpath_msgs")
        dirs += [Path(loc) for loc in (spec.submodule_search_locations or [])] if spec else []
    except (ImportError, ValueError):
        pass
    dirs.append(_PKG.parent.parent / "lcm_types")
    return [d for d in dirs if d.is_dir() and any(d.glob("*.lcm"))]


def lcm_type_name(source: str) -> list[str]:
    """Full names (package.struct) defined in .lcm source text."""
    text = re.sub(r"//[^\n]*|/\*.*?\*/", "", source, flags=re.DOTALL)
    m = re.search(r"\bpackage\s+([\w.]+)\s*;", text)
    pkg = m.group(1) + "." if m else ""
    return [pkg + s for s in re.findall(r"\bstruct\s+(\w+)", text)]


def looks_like_lcm_source(head: bytes) -> bool:
    t = head.decode("utf-8", "replace")
    return bool(re.search(r"\b(package\s+[\w.]+\s*;|struct\s+\w+\s*\{)", t))


class LcmTypeRegistry:
    """Maps an 8-byte LCM fingerprint to its generated Python class."""

    def __init__(self) -> None:
        self._by_fp: dict[bytes, type] = {}
        self._src_by_fp: dict[bytes, str] = {}
        self.notes: list[str] = []
        self._sources: set[str] = set()

    def __len__(self) -> int:
        return len(self._by_fp)

    def lookup(self, fingerprint: bytes):
        return self._by_fp.get(bytes(fingerprint))

    def source_for(self, fingerprint: bytes) -> str | None:
        """The .lcm source text that defined the type with this fingerprint (None if imported)."""
        return self._src_by_fp.get(bytes(fingerprint))

    def add_quadpath_types(self) -> None:
        """quadpath's own types: from their .lcm sources when shipped (the vectorised decoders need the
        source), else from an importable generated ``quadpath_msgs`` package."""
        dirs = quadpath_lcm_dirs()
        if dirs:
            self.add_paths(dirs[:1])
            return
        try:
            mod = importlib.import_module("quadpath_msgs")
        except ImportError:
            self.notes.append("quadpath's LCM types not found (no lcm_types/*.lcm, no quadpath_msgs package)")
            return
        for name in dir(mod):
            cls = getattr(mod, name)
            if hasattr(cls, "_get_packed_fingerprint"):
                self._by_fp[cls._get_packed_fingerprint()] = cls

    def add_paths(self, paths) -> None:
        files: list[Path] = []
        for p in paths:
            p = Path(p)
            if p.is_dir():
                files += sorted(p.glob("*.lcm"))
            elif p.is_file():
                files.append(p)
            else:
                raise DecodeError(f"--lcm-types {p}: no such file or folder")
        if not files:
            raise DecodeError(f"--lcm-types {', '.join(map(str, paths))}: no .lcm files found")
        self.add_sources([f.read_text(errors="replace") for f in files], label=", ".join(f.name for f in files))

    def add_sources(self, sources: list[str], label: str = "schema") -> None:
        """Compiles .lcm source texts with lcm-gen (once per process per text) and registers every
        struct they define."""
        new = [t for t in dict.fromkeys(sources) if t not in self._sources]
        if not new:
            return
        for text, fp, cls in _compile(new, label, self.notes):
            self._by_fp[fp] = cls
            self._src_by_fp[fp] = text
        self._sources.update(new)


_COMPILED: dict[str, list] = {}  # .lcm text -> [(fingerprint, class)], per process
_GEN_ROOT: list = []  # the process's temporary folder for generated code (kept alive here)


def _compile(texts: list[str], label: str, notes: list) -> list:
    """[(text, fingerprint, class)] for every struct of the texts; one lcm-gen run for those not yet
    compiled in this process."""
    todo = [t for t in texts if t not in _COMPILED]
    if todo:
        exe = shutil.which("lcm-gen")
        if exe is None:
            raise DecodeError("lcm-gen not found on PATH: cannot decode LCM types from .lcm definitions")
        if not _GEN_ROOT:
            _GEN_ROOT.append(tempfile.TemporaryDirectory(prefix="quadpath-lcm-"))
        out = Path(_GEN_ROOT[0].name) / f"gen{len(_COMPILED)}"
        out.mkdir()
        files = []
        for k, text in enumerate(todo):
            f = out / f"src{k}.lcm"
            f.write_text(text)
            files.append(str(f))
        r = subprocess.run([exe, "--python", "--ppath", str(out), *files], capture_output=True, text=True)
        if r.returncode != 0:
            raise DecodeError(f"lcm-gen failed on {label}: {(r.stderr or r.stdout).strip()[:300]}")
        # Import the generated modules in isolation: a package of the same name imported by someone else
        # (e.g. the build's quadpath_msgs) is set aside meanwhile and put back afterwards, untouched.
        pkgs = {full.rpartition(".")[0] for text in todo for full in lcm_type_name(text)} - {""}

        def ours(name):
            return any(name == p or name.startswith(p + ".") for p in pkgs)

        saved = {name: sys.modules.pop(name) for name in list(sys.modules) if ours(name)}
        sys.path.insert(0, str(out))
        try:
            importlib.invalidate_caches()
            for text in todo:
                result = []
                for full in lcm_type_name(text):
                    modname, _, cls_name = full.rpartition(".")
                    try:
                        mod = importlib.import_module(f"{modname}.{cls_name}" if modname else cls_name)
                        cls = getattr(mod, cls_name)
                    except Exception as e:  # a struct lcm-gen did not emit
                        notes.append(f"type {full}: not importable after lcm-gen ({e})")
                        continue
                    result.append((cls._get_packed_fingerprint(), cls))
                _COMPILED[text] = result
        finally:
            sys.path.remove(str(out))
            for name in [n for n in list(sys.modules) if ours(n)]:
                del sys.modules[name]
            sys.modules.update(saved)
    return [(t, fp, cls) for t in texts for fp, cls in _COMPILED[t]]
