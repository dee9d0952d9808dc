"""Case files: TOML parsed with tomllib, validated by the pydantic schema."""
from .schema import Case
from .loader import CaseError, load_case, loads_case

__all__ = ["Case", "CaseError", "load_case", "loads_case"]
