"""Every malformed case file must fail with a one-line CaseError that leads with the bad field.

Each file in tests/bad_cases/ states what its error must start with in its first line,
``# expect: <field>``, so adding a case needs no change here.
"""
from __future__ import annotations

from pathlib import Path

import pytest

from overwash.case import CaseError, load_case

BAD = Path(__file__).parent / "bad_cases"
BAD_FILES = sorted(BAD.glob("*.toml"))


def _expected(path: Path) -> str:
    first = path.read_text().splitlines()[0]
    assert first.startswith("# expect:"), f"{path.name}: first line must be '# expect: <field>'"
    return first.split(":", 1)[1].strip()


def test_corpus_is_large_enough():
    assert len(BAD_FILES) >= 20


@pytest.mark.parametrize("path", BAD_FILES, ids=lambda p: p.stem)
def test_bad_case_raises_one_line_naming_the_field(path: Path):
    with pytest.raises(CaseError) as info:
        load_case(path)
    msg = str(info.value)
    assert "\n" not in msg and "\r" not in msg
    # The message is "<file>: <field>: <reason>"; compare after the file name, which could
    # itself contain the field's name.
    prefix = f"{path}: "
    assert msg.startswith(prefix), msg
    body = msg[len(prefix):]
    assert body.startswith(_expected(path)), f"expected {_expected(path)!r} first, got {body!r}"
    # The loader hides pydantic's multi-line report and the traceback chain.
    assert info.value.__cause__ is None


def test_unreadable_case_file(tmp_path: Path):
    with pytest.raises(CaseError, match="cannot read case file"):
        load_case(tmp_path / "nope.toml")
