"""Set keys of a sidecar's text, keeping everything else of it: its comments (the reasons
for each chosen value) and its order.

TOML has no standard writer in Python's library; rewriting a parsed sidecar would lose its
comments, so a sidecar written from another (`flexmm design`) is the original text with
the given keys replaced (or added after the table's header) and a comment naming why.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence

__all__ = ["edit_sidecar", "toml_value"]

_HEADER = re.compile(r"^\s*\[([^\[\]]+)\]\s*(#.*)?$")


def toml_value(value: object) -> str:
    """A TOML literal of a number (repr: exact round trip), string, bool, list or flat
    mapping (an inline table)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        number = float(value)
        if not math.isfinite(number):
            raise ValueError(f"a sidecar value must be finite, got {value!r}")
        return repr(value) if isinstance(value, int) else repr(number)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + " }"
    if isinstance(value, Sequence):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML literal for {type(value).__name__}")


def _key(line: str) -> str | None:
    stripped = line.strip()
    if not stripped or stripped.startswith("#") or "=" not in stripped:
        return None
    return stripped.split("=", 1)[0].strip().strip('"')


def _depth(line: str) -> int:
    """Open brackets minus closed ones outside strings and comments."""
    depth, quote = 0, ""
    for ch in line:
        if quote:
            if ch == quote:
                quote = ""
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            break
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
    return depth


def edit_sidecar(text: str, changes: Mapping[str, Mapping[str, object]], comment: str) -> str:
    """``text`` with ``changes`` = {table: {key: value}} set: a key's old line (and its
    continuation lines) removed, the new ``key = value  # comment`` put right after the
    table's header; a table the text lacks is appended."""
    lines = text.splitlines()
    for table, values in changes.items():
        start = next(
            (
                i
                for i, line in enumerate(lines)
                if (m := _HEADER.match(line)) and m.group(1).strip() == table
            ),
            None,
        )
        if start is None:
            lines += ["", f"[{table}]"]
            start = len(lines) - 1
        end = next((i for i in range(start + 1, len(lines)) if _HEADER.match(lines[i])), len(lines))
        kept = []
        i = start + 1
        while i < end:
            key = _key(lines[i])
            if key in values:
                depth = _depth(lines[i])
                i += 1
                while depth > 0 and i < end:  # a value over several lines
                    depth += _depth(lines[i])
                    i += 1
                continue
            kept.append(lines[i])
            i += 1
        new = [f"{key} = {toml_value(value)}  # {comment}" for key, value in values.items()]
        lines = lines[: start + 1] + new + kept + lines[end:]
    return "\n".join(lines) + "\n"
