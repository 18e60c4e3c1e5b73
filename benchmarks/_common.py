"""What the benchmarks share: stopping a program they started, reading and writing their JSON figures, decoding an
LCM message that may not decode. Imported by the scripts of this folder (run as ``python benchmarks/NAME.py``)."""
from __future__ import annotations

import json
import subprocess


def wait_stderr(proc: subprocess.Popen, timeout: float) -> str:
    """What a started program wrote on stderr once it exits, killed after ``timeout`` seconds [s] if it has not."""
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return err


def read_json(path: str):
    """The JSON document in the file ``path``."""
    with open(path) as f:
        return json.load(f)


def write_json(path: str | None, figures) -> None:
    """Writes the figures to ``path`` (a benchmark's --json FILE), indented; nothing where ``path`` is empty."""
    if path:
        with open(path, "w") as f:
            json.dump(figures, f, indent=2)


def decode_or_none(message_type, data: bytes):
    """The LCM message of ``message_type`` in ``data``, None where it does not decode."""
    try:
        return message_type.decode(data)
    except Exception:
        return None
