"""Write docs/settings.md from the settings models: every field, its default and its description.

python scripts/settings_doc.py
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel

from arcus.runtime.settings import ArcusSettings

HEAD = """# Settings

`arcus run|daemon|sim --config arcus.toml` reads one TOML file; every field is optional and these are the
defaults (`runtime/settings.py` says what each means). An unknown field or a bad value is
refused with the file and the field named (exit 2). Written by `scripts/settings_doc.py`; a test checks it.
"""


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)


def render(settings: ArcusSettings) -> str:
    """Return the page."""
    top, tables = [], []
    for name, field in type(settings).model_fields.items():
        value = getattr(settings, name)
        if isinstance(value, BaseModel):
            tables.append("")
            tables.append(f"[{name}]")
            for sub, info in type(value).model_fields.items():
                note = f"  # {info.description}" if info.description else ""
                tables.append(f"{sub} = {_toml(getattr(value, sub))}{note}")
        else:
            note = f"  # {field.description}" if field.description else ""
            top.append(f"{name} = {_toml(value)}{note}")
    return HEAD + "\n```toml\n" + "\n".join(top + tables) + "\n```\n"


if __name__ == "__main__":
    Path(__file__).resolve().parents[1].joinpath("docs", "settings.md").write_text(render(ArcusSettings()))
