"""The skip rule of tests/conftest.py: a skip that does not name a missing optional
dependency fails the run, and pytest's closing line still reports the counts."""

from __future__ import annotations

from pathlib import Path

CONFTEST = Path(__file__).with_name("conftest.py")

CASES = '''
import pytest

@pytest.mark.skipif(True, reason="needs bmh_no_such_module_a (test extra)")
def test_marker_waits_for_a_missing_module():
    pass

def test_call_waits_for_a_missing_program():
    pytest.skip("needs bmh-no-such-program and pytest")

def test_importorskip_with_the_needs_reason():
    pytest.importorskip("bmh_no_such_module_b", reason="needs bmh_no_such_module_b")

def test_missing_absolute_path():
    pytest.skip("needs /nonexistent/bmh/chromedriver (apt-get install chromium-driver)")

def test_waits_for_an_installed_module():
    pytest.skip("needs pytest")

def test_waits_for_an_existing_program(tmp_path):
    pytest.skip("needs {exe}")

def test_free_text_reason():
    pytest.skip("the seat branch has not landed")

def test_importorskip_default_reason():
    pytest.importorskip("bmh_no_such_module_c")

@pytest.fixture
def guarded():
    pytest.skip("fixture not ready")

def test_skip_in_a_fixture(guarded):
    pass

@pytest.mark.xfail(strict=True, reason="a documented miss")
def test_xfail_is_not_a_skip():
    assert False
'''


def _run(pytester, body: str):
    pytester.makeconftest(CONFTEST.read_text(encoding="utf-8"))
    pytester.makepyfile(test_cases=body)
    return pytester.runpytest_subprocess("-p", "no:cacheprovider", "-rs")


def test_only_skips_for_missing_dependencies_pass(pytester, tmp_path):
    exe = tmp_path / "tool"
    exe.write_text("#!/bin/sh\n")
    exe.chmod(0o755)
    res = _run(pytester, CASES.replace("{exe}", str(exe)))
    res.assert_outcomes(skipped=4, failed=4, errors=1, xfailed=1)
    out = res.stdout.str()
    for name in ("test_waits_for_an_installed_module", "test_waits_for_an_existing_program",
                 "test_free_text_reason", "test_importorskip_default_reason"):
        assert f"unexpected skip of test_cases.py::{name}" in out, name
    assert "which is installed (reason: 'needs pytest')" in out
    assert "a skip must say 'needs <optional dependency>' (reason: 'the seat branch has not landed')" in out
    # the closing line CI reads is there, with every count
    assert res.stdout.lines[-1].startswith("=") and "4 failed, 4 skipped, 1 xfailed, 1 error" in res.stdout.lines[-1]
    assert res.ret == 1


def test_a_module_level_skip_must_name_its_dependency(pytester):
    pytester.makeconftest(CONFTEST.read_text(encoding="utf-8"))
    pytester.makepyfile(test_ok='''
import pytest
pytest.importorskip("bmh_no_such_module_d", reason="needs bmh_no_such_module_d")

def test_x():
    pass
''', test_bad='''
import pytest
pytest.skip("generic_seat is not available", allow_module_level=True)

def test_y():
    pass
''')
    res = pytester.runpytest_subprocess("-p", "no:cacheprovider")
    out = res.stdout.str()
    assert "unexpected skip of test_bad.py" in out and "unexpected skip of test_ok.py" not in out
    assert res.ret != 0
    assert "1 skipped, 1 error" in res.stdout.lines[-1]
