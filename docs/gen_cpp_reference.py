"""The C++ reference pages, one per public header, rendered from the headers' ``///`` comments.

Run by MkDocs as a hook (``hooks:`` in ``mkdocs.yml``): every ``cpp/include/quadpath/**/*.hpp`` becomes the
generated page ``reference/cpp/<path below quadpath/>.md``, with an index page grouping them by folder, and the
nav entry that points at ``reference/cpp/index.md`` becomes that index followed by the pages. Nothing is
written into the source tree. ``python docs/gen_cpp_reference.py OUT_DIR`` writes the same pages into OUT_DIR,
to read them without building the site.

What is rendered: a header's leading ``///`` block (before its first declaration) as the page's introduction;
each ``///``-documented declaration at namespace level as a section (its declaration as written, then its
comment); the ``///`` and ``///<`` documented members of a struct, class or enum as a list under it (private
and protected members are left out). Undocumented declarations are left out: the comment is the reference.
"""
from __future__ import annotations

import re
import sys
from dataclasses import dataclass, field
from pathlib import Path

#: Where the public headers are, relative to the repository (the folder of mkdocs.yml).
HEADER_ROOT = Path("cpp") / "include" / "quadpath"
#: Where the generated pages go, relative to the docs folder.
PAGE_ROOT = "reference/cpp"
INDEX = f"{PAGE_ROOT}/index.md"

_TYPE_RE = re.compile(r"\b(enum\s+class|enum\s+struct|enum|struct|class|union)\s+(\w+)")
_MAX_DECL_LINES = 12


@dataclass
class Item:
    """One documented declaration: its text as written, its comment, its documented members."""
    decl: str
    doc: list[str]
    members: list["Item"] = field(default_factory=list)


@dataclass
class Header:
    rel: Path                       # below HEADER_ROOT, e.g. controller.hpp or core/controller.hpp
    intro: list[str]
    items: list[Item]

    @property
    def page(self) -> str:
        return f"{PAGE_ROOT}/{self.rel.with_suffix('').as_posix()}.md"


def _code_of(line: str) -> str:
    """The line without its comment and without the contents of string and character literals."""
    line = re.sub(r'"(?:\\.|[^"\\])*"', '""', line)
    line = re.sub(r"'(?:\\.|[^'\\])*'", "''", line)
    return line.split("//", 1)[0]


def _comment_of(line: str, marker: str) -> str:
    return line.split(marker, 1)[1].strip()


def parse_header(text: str, rel: Path) -> Header:
    """The documented declarations of one header."""
    lines = text.splitlines()
    intro: list[str] = []
    items: list[Item] = []
    stack: list[list] = []          # [kind, item or None, visible]; kind: namespace, type, enum, other
    pending: list[str] = []
    seen_decl = False
    last_member: Item | None = None
    i = 0
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if stripped.startswith("///<"):                    # a trailing comment continued on its own line
            if last_member is not None:
                last_member.doc.append(_comment_of(stripped, "///<"))
            i += 1
            continue
        if stripped.startswith("///"):
            pending.append(stripped[3:].strip())
            i += 1
            continue
        code = _code_of(line).strip()
        if not code:
            if not stripped:                             # a blank line ends a file comment, not a symbol's
                if pending and not seen_decl:
                    intro.extend(pending + [""])
                    pending = []
            i += 1
            continue
        if code.startswith("#") or code.startswith("namespace") or code.startswith("}"):
            if pending and not seen_decl:
                intro.extend(pending + [""])
            pending = []
            if code.startswith("namespace") and "{" in code:
                stack.append(["namespace", None, True])
            elif code.startswith("}"):                   # "}", "};", "} else {": the braces it closes and opens
                net = code.count("{") - code.count("}")
                for _ in range(-net):
                    if stack:
                        stack.pop()
                for _ in range(net):
                    stack.append(["other", None, True])
            i += 1
            continue
        m = re.match(r"(public|private|protected)\s*:", code)
        if m:
            types = [s for s in stack if s[0] in ("type", "enum")]
            if types:
                types[-1][2] = m.group(1) == "public"
            pending = []
            i += 1
            continue
        # a declaration: its lines until it ends (at parenthesis depth 0: a ';' with its braces closed, a '{' that
        # opens a body, a trailing ///< comment, or an enumerator's ','), or until the next /// comment
        decl_lines: list[str] = []
        codes: list[str] = []
        trailing = ""
        in_enum = bool(stack) and stack[-1][0] == "enum"
        j = i
        while j < len(lines) and len(decl_lines) < _MAX_DECL_LINES:
            raw = lines[j]
            if j > i and raw.strip().startswith("///") and not raw.strip().startswith("///<"):
                break                                    # the next symbol's comment: this declaration is over
            if "///<" in raw:
                trailing = _comment_of(raw, "///<")
            c = _code_of(raw)
            decl_lines.append(c.rstrip())
            codes.append(c)
            joined = "".join(codes)
            depth = joined.count("(") - joined.count(")")
            closed = joined.count("{") <= joined.count("}")
            j += 1
            opens_body = c.rstrip().endswith("{") and (")" in joined or _TYPE_RE.search(joined.split("(")[0]))
            ends = (closed and ";" in c) or opens_body or "///<" in raw
            if depth <= 0 and (ends or (in_enum and c.rstrip().endswith(","))):
                break
        joined = " ".join(codes)
        doc = pending + ([trailing] if trailing else [])
        pending = []
        in_types = [s for s in stack if s[0] in ("type", "enum")]
        inside_other = any(s[0] == "other" for s in stack)
        visible = all(s[2] for s in in_types)
        opens = joined.count("{") - joined.count("}")
        type_match = _TYPE_RE.match(joined.strip().removeprefix("template").strip()) or _TYPE_RE.search(
            joined.split("(")[0])
        item = None
        if doc and visible and not inside_other:
            item = Item(decl=_clean_decl(decl_lines), doc=doc)
            if in_types and in_types[-1][1] is not None:
                in_types[-1][1].members.append(item)
                last_member = item
            else:
                items.append(item)
                last_member = None
            seen_decl = True
        elif not in_types:
            seen_decl = True
        if opens > 0:
            kind = "other"
            if type_match and joined.rstrip().endswith("{"):
                kind = "enum" if type_match.group(1).startswith("enum") else "type"
            default_visible = not (type_match and type_match.group(1) == "class")
            for n in range(opens):
                stack.append([kind, item if n == opens - 1 else None, default_visible if kind == "type" else True])
        elif opens < 0:
            for _ in range(-opens):
                if stack:
                    stack.pop()
        i = j
    return Header(rel=rel, intro=_paragraphs(intro), items=items)


def _clean_decl(decl_lines: list[str]) -> str:
    text = "\n".join(decl_lines).strip()
    text = re.sub(r"\s*\{\s*$", "", text)                 # a body that opens here: the declaration only
    text = re.sub(r"\s*:\s*$", "", text)
    lines = text.splitlines()
    if not lines:
        return text
    indent = min((len(line) - len(line.lstrip()) for line in lines[1:] if line.strip()), default=0)
    first = lines[0].strip()
    rest = [line[indent:] if len(line) >= indent else line for line in lines[1:]]
    return "\n".join([first, *rest])


def _paragraphs(lines: list[str]) -> list[str]:
    out, cur = [], []
    for line in lines:
        if line:
            cur.append(line)
        elif cur:
            out.append(" ".join(cur))
            cur = []
    if cur:
        out.append(" ".join(cur))
    return out


def escape(text: str) -> str:
    """Comment text as Markdown that shows it as written: code spans kept, markup characters escaped elsewhere."""
    parts = text.split("`")
    if len(parts) % 2 == 0:                                  # an unmatched backtick: no code spans at all
        parts = [text.replace("`", "'")]
    out = []
    for n, part in enumerate(parts):
        if n % 2:
            out.append(f"`{part}`")
            continue
        part = part.replace("\\", "\\\\").replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
        for ch in "*_[]#":
            part = part.replace(ch, "\\" + ch)
        out.append(part)
    return "".join(out)


def _name(decl: str) -> str:
    head = decl.split("\n")[0]
    m = _TYPE_RE.search(head.split("(")[0])
    if m:
        return m.group(2)
    before = head.split("(")[0] if "(" in head else re.split(r"[{=;]", head)[0]
    words = re.findall(r"[~\w:]+|operator\S+", before)
    return words[-1] if words else head.strip()


def _sentence(text: str) -> str:
    m = re.match(r"(.+?[.:])(?=\s+[A-Z]|$)", text)
    return m.group(1) if m else text


def render_header(h: Header) -> str:
    title = f"quadpath/{h.rel.as_posix()}"
    out = [f"# `{title}`", ""]
    for para in h.intro:
        out += [escape(para), ""]
    out += ["```cpp", f'#include "{title}"', "```", ""]
    for item in h.items:
        out += [f"## `{_name(item.decl)}`", "", "```cpp", item.decl, "```", ""]
        for para in _paragraphs(item.doc):
            out += [escape(para), ""]
        for member in item.members:
            decl = " ".join(line.strip() for line in member.decl.splitlines()).rstrip(",").strip()
            out.append(f"- {_code_span(decl)}: {escape(' '.join(_paragraphs(member.doc)))}")
        if item.members:
            out.append("")
    return "\n".join(out)


def _code_span(text: str) -> str:
    ticks = "``" if "`" in text else "`"
    return f"{ticks} {text} {ticks}" if ticks == "``" else f"`{text}`"


def render_index(headers: list[Header]) -> str:
    out = ["# C++ reference", "",
           "One page per public header of `cpp/include/quadpath/`, rendered from its `///` comments when this site "
           "is built (`docs/gen_cpp_reference.py`). An onboard project includes them from the installed library "
           "(`find_package(quadpath)`, target `quadpath::core`; see [C++](../../cpp.md)).", ""]
    for group, members in _groups(headers).items():
        out += [f"## `quadpath/{group}`" if group else "## `quadpath/`", ""]
        for h in members:
            link = Path(h.page).relative_to(PAGE_ROOT).as_posix()
            summary = escape(_sentence(h.intro[0])) if h.intro else ""
            out.append(f"- [`{h.rel.as_posix()}`]({link})" + (f": {summary}" if summary else ""))
        out.append("")
    return "\n".join(out)


def _groups(headers: list[Header]) -> dict[str, list[Header]]:
    groups: dict[str, list[Header]] = {}
    for h in headers:
        parent = h.rel.parent.as_posix()
        groups.setdefault("" if parent == "." else parent + "/", []).append(h)
    return groups


def collect(repo: Path) -> list[Header]:
    root = repo / HEADER_ROOT
    paths = sorted(root.glob("**/*.hpp"))
    if not paths:
        raise FileNotFoundError(f"gen_cpp_reference: no headers under {root}")
    return [parse_header(p.read_text(encoding="utf-8"), p.relative_to(root)) for p in paths]


def pages(repo: Path) -> dict[str, str]:
    """{page path below docs/: Markdown} for the index and every header."""
    headers = collect(repo)
    out = {INDEX: render_index(headers)}
    out.update({h.page: render_header(h) for h in headers})
    return out


# ---- the MkDocs hook ----

def _repo(config) -> Path:
    return Path(config["config_file_path"]).resolve().parent


def on_config(config):
    """The nav entry that points at the index becomes the index and one entry per header, by folder."""
    headers = collect(_repo(config))
    entries: list = [{"Overview": INDEX}]
    for group, members in _groups(headers).items():
        pages_of = [{h.rel.name: h.page} for h in members]
        if group:
            entries.append({group.rstrip("/"): pages_of})
        else:
            entries.extend(pages_of)

    def replace(nav):
        if isinstance(nav, list):
            return [replace(x) for x in nav]
        if isinstance(nav, dict):
            return {k: (entries if v == INDEX else replace(v)) for k, v in nav.items()}
        return nav

    if config.get("nav"):
        config["nav"] = replace(config["nav"])
    return config


def on_files(files, config):
    from mkdocs.structure.files import File

    for path, text in pages(_repo(config)).items():
        files.append(File.generated(config, path, content=text))
    return files


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python docs/gen_cpp_reference.py OUT_DIR", file=sys.stderr)
        return 2
    out = Path(argv[0])
    for path, text in pages(Path(__file__).resolve().parents[1]).items():
        target = out / path
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
