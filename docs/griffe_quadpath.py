"""A Griffe extension for the Python API pages (``extensions:`` in ``mkdocs.yml``); the docstrings stay as written.

- **Re-exports are the API.** quadpath's packages (``quadpath``, ``quadpath.io``, ``quadpath.analysis``, ...) name
  their public objects by importing them into ``__init__.py`` from the modules that define them (and from the
  compiled core, ``quadpath._core``), mostly without ``__all__``. Griffe counts an imported name as private unless
  ``__all__`` lists it, so such a package would render empty. Here a name that a module of quadpath imports from
  quadpath itself (not a module, not an underscore name) is public, where that module has no ``__all__``; a module
  with ``__all__`` keeps it as it is.
- **Docstrings as their author meant them.** The docstrings are reST-flavoured prose with units in brackets
  (``state [x, y, z, psi] [m, rad]``). In Markdown two bracket groups in a row are a reference link, which the
  strict build reports as a broken cross-reference; so brackets outside code are escaped, and the reST roles
  (``:class:`Limits```) become code spans. Indented and fenced code blocks are left alone.
"""
from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|attr|data|exc|obj|const|ref|term):`~?([^`]+)`")
_LINK = re.compile(r"\[[^\]\n]*\]\([^)\n]*\)")


def _escape_brackets(segment: str) -> str:
    """Brackets escaped, except in a Markdown link ``[text](url)``."""
    out, pos = [], 0
    for m in _LINK.finditer(segment):
        out.append(segment[pos:m.start()].replace("[", "\\[").replace("]", "\\]"))
        out.append(m.group(0))
        pos = m.end()
    out.append(segment[pos:].replace("[", "\\[").replace("]", "\\]"))
    return "".join(out)


def markdown_safe(text: str) -> str:
    """A docstring's text with reST roles as code spans and brackets outside code escaped."""
    lines, fenced = [], False
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
            lines.append(line)
            continue
        if fenced or line.startswith("    ") or line.startswith("\t"):
            lines.append(line)
            continue
        line = _ROLE.sub(lambda m: "``" + m.group(1) + "``", line)
        parts = re.split(r"(`+[^`]*`+)", line)
        lines.append("".join(p if p.startswith("`") else _escape_brackets(p) for p in parts))
    return "\n".join(lines)


def _is_quadpath_object(alias: Any) -> bool:
    if not alias.target_path.startswith("quadpath"):
        return False
    try:
        return not alias.final_target.is_module
    except Exception:  # an alias griffe cannot resolve is not documented  # noqa: BLE001
        return False


class QuadpathDocs(griffe.Extension):
    """Public re-exports and Markdown-safe docstrings for the quadpath package."""

    def on_package(self, *, pkg: griffe.Module, **kwargs: Any) -> None:
        if pkg.name == "quadpath":
            self._walk(pkg)

    on_package_loaded = on_package  # the name older Griffe releases call this hook by

    def _walk(self, obj: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = markdown_safe(obj.docstring.value)
        is_module = obj.is_module
        has_all = is_module and bool(obj.exports)
        for name, member in list(obj.members.items()):
            if member.is_alias:
                if is_module and not has_all and not name.startswith("_") and _is_quadpath_object(member):
                    member.public = True
                continue
            if member.is_module or member.is_class:
                self._walk(member)
            elif member.docstring is not None:
                member.docstring.value = markdown_safe(member.docstring.value)
