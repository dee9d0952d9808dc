"""Read a case file and turn every kind of bad input into one line that names the field."""
from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from .schema import Case


class CaseError(ValueError):
    """A case file that cannot be run; str() is a single line naming the field."""


def _loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "case"


def _one_line(err: ValidationError, data: dict | None = None) -> str:
    e = err.errors()[0]
    parts = tuple(p for p in e["loc"] if p not in ("function-after",))
    geometry = (data or {}).get("geometry")
    if parts[:3] == ("geometry", "plate", 0) and isinstance(geometry, dict) \
            and isinstance(geometry.get("plate"), dict):
        parts = parts[:2] + parts[3:]  # one [geometry.plate] table: no index in its name
    loc = _loc(parts)
    msg = e["msg"].removeprefix("Value error, ")
    if e["type"] == "extra_forbidden":
        msg = "unknown key"
    elif e["type"] == "missing":
        msg = "missing required key"
    more = len(err.errors()) - 1
    # Whole-case checks (loc empty) already name their field in the message.
    line = msg if loc == "case" and e["type"] == "value_error" else f"{loc}: {msg}"
    if more:
        line += f" (and {more} more error{'s' if more > 1 else ''})"
    return line.replace("\n", " ")


def _set_dotted(data: dict, dotted: str, value: Any) -> None:
    """data[a][b]... = value for "a.b...": an integer part indexes an array of tables
    ("geometry.plate.1.density"); an array of one table takes its keys directly."""
    keys = dotted.split(".")
    d = data
    for k in keys[:-1]:
        if isinstance(d, list):
            if k.isdigit() and int(k) < len(d):
                d = d[int(k)]
                continue
            if len(d) != 1:
                raise CaseError(f"--set {dotted}: {k!r} is not an index of the array of tables")
            d = d[0]
        d = d.setdefault(k, {})
    if isinstance(d, list):
        if len(d) != 1:
            raise CaseError(f"--set {dotted}: name the table of the array by its index")
        d = d[0]
    d[keys[-1]] = value


def parse_overrides(items) -> dict[str, Any]:
    """KEY=VALUE strings (a dotted case key, a TOML value) as a dict for loads_case's
    overrides, e.g. ["solver.well_balanced=false"]; CaseError names the bad item."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        try:
            if not sep or not key.strip():
                raise ValueError
            out[key.strip()] = tomllib.loads(f"v = {value.strip()}")["v"]
        except (ValueError, tomllib.TOMLDecodeError):
            raise CaseError(f"--set {item}: expected KEY=VALUE with a TOML value") from None
    return out


def loads_case(text: str, base_dir: Path | None = None, overrides: dict[str, Any] | None = None,
               source: str = "<string>") -> Case:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(f"{source}: TOML syntax error: {exc}".replace("\n", " ")) from None
    for k, v in (overrides or {}).items():
        if v is not None:
            _set_dotted(data, k, v)
    try:
        case = Case.model_validate(data)
    except ValidationError as exc:
        raise CaseError(f"{source}: {_one_line(exc, data)}") from None
    paddle = case.geometry.paddle
    if paddle is not None and paddle.file is not None:
        path = paddle.file if paddle.file.is_absolute() else (base_dir or Path.cwd()) / paddle.file
        paddle.file = path
        from ..bodies.paddle import read_motion_file  # late import: case stays light

        try:
            read_motion_file(path)
        except (OSError, ValueError) as exc:
            raise CaseError(f"{source}: geometry.paddle.file: {exc}".replace("\n", " ")) from None
    return case


def load_case(path: str | Path, overrides: dict[str, Any] | None = None) -> Case:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise CaseError(f"{path}: cannot read case file: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise CaseError(f"{path}: case file is not UTF-8 text") from None
    return loads_case(text, base_dir=path.parent, overrides=overrides, source=str(path))
