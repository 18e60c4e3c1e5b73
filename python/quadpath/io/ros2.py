"""ROS 2 bags: a rosbag2 folder, or one of its storage files.

- ``.db3`` (sqlite3) storage files are read with Python's sqlite3, read-only (sqlite checks the file's
  structure; there is no compression inside a storage file); message sizes are checked in the query.
- ``.mcap`` storage files are MCAP (:mod:`quadpath.io.mcapfile`).
- A folder's storage files are read one by one: opening the folder itself with rosbags can yield nothing
  when metadata.yaml's QoS disagrees with the storage file (log-formats.md). The files metadata.yaml names
  must be regular files inside the folder; any other is ignored with a warning and never opened.
"""
from __future__ import annotations

from pathlib import Path

from ..errors import LimitExceeded, UnreadableLogError
from .base import Channel, LogReader, _detect, register_reader
from .files import confined, read_limited

SQLITE_MAGIC = b"SQLite format 3\x00"


def _first_line(e: Exception) -> str:
    lines = [ln for ln in str(e).splitlines() if ln.strip()]
    return lines[0] if lines else type(e).__name__


@register_reader
class Ros2Db3Reader(LogReader):
    """A rosbag2 sqlite3 storage file, read with Python's sqlite3 (read-only, ``immutable``: nothing is
    ever written beside the input) in time order. Embedded definitions (``message_definitions``) become
    the channels' schemas; without them the standard types decode the messages."""

    format = "ros2-db3"
    extensions = (".db3",)

    magic = SQLITE_MAGIC

    def _messages(self):
        import sqlite3
        import urllib.parse

        uri = "file:" + urllib.parse.quote(str(self.path.resolve())) + "?mode=ro&immutable=1"
        try:
            con = sqlite3.connect(uri, uri=True)
        except sqlite3.Error as e:
            raise UnreadableLogError(f"{self.path}: sqlite cannot open it: {e}") from None
        try:
            try:
                tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
                if not {"topics", "messages"} <= tables:
                    raise UnreadableLogError(f"{self.path}: an sqlite file without the rosbag2 tables "
                                             "(topics, messages): not a ROS 2 bag")
                defs = {}
                if "message_definitions" in tables:
                    for ttype, enc, text in con.execute(
                            "SELECT topic_type, encoding, substr(encoded_message_definition, 1, ?) "
                            "FROM message_definitions", (self.limits.schema_bytes,)):
                        if enc == "ros2msg" and text:
                            defs[ttype] = text.encode() if isinstance(text, str) else bytes(text)
                by_id = {}
                for tid, name, ttype, fmt in con.execute(
                        "SELECT id, name, type, serialization_format FROM topics"):
                    ch = self.add_channel(name, Channel(
                        topic=str(name), type_name=str(ttype), encoding="cdr" if fmt == "cdr" else str(fmt),
                        schema_encoding="ros2msg" if ttype in defs else "", schema_data=defs.get(ttype, b"")))
                    by_id[tid] = ch
                (total,) = con.execute("SELECT count(*) FROM messages").fetchone()
                rows = con.execute("SELECT topic_id, timestamp, CASE WHEN length(data) <= ? THEN data END, "
                                   "length(data) FROM messages ORDER BY timestamp, id",
                                   (self.limits.message_bytes,))
            except sqlite3.Error as e:
                raise UnreadableLogError(f"{self.path}: not a readable rosbag2 sqlite file: {e}") from None
            n = 0
            try:
                for tid, t, data, length in rows:
                    n += 1
                    if n & 1023 == 0 and total:
                        self.bytes_read = int(self.size * n / total)
                    ch = by_id.get(tid)
                    if ch is None:
                        continue
                    if data is None:
                        if length is not None:
                            self.warn(str(LimitExceeded("message_bytes", length, self.limits.message_bytes,
                                                        f"message on {ch.topic} skipped")))
                        continue
                    yield ch, int(t), bytes(data) if ch.wanted else None
            except sqlite3.Error as e:
                self.warn(f"read stopped after {n} messages: sqlite: {e}")
        finally:
            con.close()


def _load_yaml(text: str) -> dict:
    try:
        import yaml

        return yaml.safe_load(text) or {}
    except ImportError:  # rosbags itself depends on ruamel.yaml
        from ruamel.yaml import YAML

        return YAML(typ="safe").load(text) or {}


@register_reader
class Ros2FolderReader(LogReader):
    """A rosbag2 folder: its storage files (MCAP or .db3) in the order metadata.yaml lists them."""

    format = "ros2-folder"

    @classmethod
    def detect(cls, path, head):
        return head is None and ((path / "metadata.yaml").is_file() or any(path.glob("*.db3"))
                                 or any(path.glob("*.mcap")))

    def __init__(self, path, limits=None):
        super().__init__(path, limits)
        files: list[Path] = []
        meta = self.path / "metadata.yaml"
        if meta.is_file():
            try:
                info = _load_yaml(read_limited(meta, self.limits.schema_bytes, "metadata.yaml").decode(
                    "utf-8", "replace"))
                info = info.get("rosbag2_bagfile_information", {}) if isinstance(info, dict) else {}
                names = info.get("relative_file_paths", []) if isinstance(info, dict) else []
                names = names if isinstance(names, list) else []
                for name in names:
                    f = confined(self.path, name)
                    if f is None:
                        self.warn(f"metadata.yaml names {str(name)[:200]!r}, which is no regular file inside "
                                  "the bag folder: ignored (not opened)")
                    else:
                        files.append(f)
            except Exception as e:  # a broken metadata.yaml: fall back to the files present
                self.notes.append(f"metadata.yaml unreadable ({type(e).__name__}: {_first_line(e)[:200]}); "
                                  "using the storage files present")
        if not files:
            files = [f for f in sorted(list(self.path.glob("*.mcap")) + list(self.path.glob("*.db3")))
                     if confined(self.path, f.name) is not None]
        if not files:
            raise UnreadableLogError(f"{self.path}: ROS 2 bag folder without storage files (.mcap/.db3)")
        self.files = list(dict.fromkeys(files))

    def _messages(self):
        for f in self.files:
            try:
                sub = _detect(f)(f, self.limits)
            except Exception as e:
                self.warn(f"{f.name}: skipped: {e}")
                continue
            # one set of channels, one routing and one budget across the storage files
            sub.channels, sub._route, sub.budget = self.channels, self._route, self.budget
            try:
                yield from sub._messages()
            except UnreadableLogError as e:
                self.warn(str(e))
            self.profile = sub.profile or self.profile
            for w in sub.warnings:
                self.warn(f"{f.name}: {w}")
            self.notes.extend(f"{f.name}: {n}" for n in sub.notes)
