"""The case-file reference, generated from the schema so that it cannot drift from it.

    python -m overwash.case.reference > docs/case-reference.md
"""
from __future__ import annotations

import typing

from pydantic import BaseModel

from . import schema

TABLES = [
    ("", schema.Case, "top level"),
    ("fluid", schema.Fluid, "the water"),
    ("resolution", schema.Resolution, "particles and kernel"),
    ("geometry", schema.Geometry, "what the basin is made of"),
    ("[geometry.fluid]", schema.FluidRegion, "water regions (array of tables)"),
    ("[geometry.wall]", schema.Wall, "fixed walls (array of tables)"),
    ("geometry.paddle", schema.Paddle, "the piston wave maker"),
    ("geometry.plate", schema.Plate, "a floating elastic plate (Section 3.2 of the paper); "
     "several as [[geometry.plate]]"),
    ("time", schema.Time, "time control"),
    ("solver", schema.Solver, "the ISPH solver"),
    ("output", schema.Output, "probes and snapshots"),
]


def _type_name(annotation) -> str:
    text = str(annotation)
    for junk in ("typing.", "pathlib.", "overwash.case.schema.", "<class '", "'>"):
        text = text.replace(junk, "")
    text = text.replace("Annotated[", "").split(", Strict")[0].split(", FieldInfo")[0]
    return text + "]" * (text.count("[") - text.count("]"))  # Optional[Annotated[..]] cut above


def reference() -> str:
    out = ["# Case-file reference", "",
           "Generated from `overwash.case.schema` by `python -m overwash.case.reference`; a test "
           "checks that this file matches the schema.", ""]
    for name, model, what in TABLES:
        title = f"`[{name}]`" if name and not name.startswith("[") else (f"`[{name}]`" if name else "top level")
        out += [f"## {title}: {what}", "", "| key | type | default | meaning |", "|---|---|---|---|"]
        for key, field in model.model_fields.items():
            ann = field.annotation
            origin = typing.get_origin(ann)
            if isinstance(ann, type) and issubclass(ann, BaseModel):
                continue
            if origin is list and typing.get_args(ann) and isinstance(typing.get_args(ann)[0], type) \
                    and issubclass(typing.get_args(ann)[0], BaseModel):
                continue
            if field.is_required():
                default = "**required**"
            elif field.default_factory is not None:
                default = f"`{field.default_factory()!r}`"
            else:
                default = f"`{field.default!r}`"
            desc = (field.description or "").replace("|", "\\|")
            out.append(f"| `{key}` | {_type_name(ann)} | {default} | {desc} |")
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":
    print(reference())
