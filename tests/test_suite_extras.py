"""The suite refuses to skip a module whose test-extra import is missing (README test command)."""

from __future__ import annotations

from pathlib import Path

import pytest

CONFTEST = Path(__file__).with_name("conftest.py").read_text(encoding="utf-8")
MISSING = """
import pytest

mod = pytest.importorskip("bearing_data_no_such_module")


def test_x():
    assert mod
"""


def test_a_missing_extra_fails_the_run(pytester: pytest.Pytester) -> None:
    pytester.makeconftest(CONFTEST)
    pytester.makepyfile(test_needs_extra=MISSING)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider")
    result.assert_outcomes(errors=1)
    result.stdout.fnmatch_lines(["*the test extra is not fully installed; run pip install torch*"])


def test_the_skip_comes_back_when_asked_for(
    pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("BEARING_DATA_ALLOW_MISSING_EXTRAS", "1")
    pytester.makeconftest(CONFTEST)
    pytester.makepyfile(test_needs_extra=MISSING)
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider")
    result.assert_outcomes(skipped=1)
