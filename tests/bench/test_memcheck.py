"""``benchmarks/memcheck.py``: each checker's set-up, valgrind's report counting, the command line."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from marl_land.bench import memcheck


def test_malloc_check_sets_glibcs_checks_and_preloads_their_library(tmp_path: Path) -> None:
    prefix, env = memcheck.checker_setup("malloc-check", tmp_path)
    assert prefix == [] and env["MALLOC_CHECK_"] == "3" and env["MALLOC_PERTURB_"] == "165"
    lib = next((p for p in memcheck.MALLOC_DEBUG_LIBS if Path(p).exists()), None)
    if lib is not None:  # glibc >= 2.34 keeps the checks in it
        assert lib in env["LD_PRELOAD"].split()


def test_valgrind_runs_memcheck_on_children_with_the_suppressions(tmp_path: Path) -> None:
    if memcheck.shutil.which("valgrind") is None:
        with pytest.raises(ValueError, match="valgrind is not installed"):
            memcheck.checker_setup("valgrind", tmp_path)
        return
    prefix, env = memcheck.checker_setup("valgrind", tmp_path)
    assert "--tool=memcheck" in prefix and "--trace-children=yes" in prefix
    assert f"--suppressions={memcheck.SUPPRESSIONS}" in prefix and memcheck.SUPPRESSIONS.is_file()
    assert env["PYTHONMALLOC"] == "malloc"
    with pytest.raises(ValueError, match="checker must be one of"):
        memcheck.checker_setup("asan", tmp_path)


def test_valgrind_reports_are_counted_by_kind(tmp_path: Path) -> None:
    (tmp_path / "valgrind.11.log").write_text(
        "==11== Invalid write of size 4\n==11==    at 0x1: f (a.c:1)\n==11== Invalid read of size 8\n"
        "==11== Invalid write of size 4\n==11== ERROR SUMMARY: 3 errors from 2 contexts\n"
    )
    (tmp_path / "valgrind.12.log").write_text("==12== Invalid free() / delete / delete[] / realloc()\n")
    assert memcheck.valgrind_errors(tmp_path) == {
        "Invalid write of size 4": 2,
        "Invalid read of size 8": 1,
        "Invalid free() / delete / delete[] / realloc()": 1,
    }


def test_the_command_line_runs_the_command_and_prints_json(tmp_path: Path, capsys) -> None:
    code = "import os, sys; print(os.environ['MALLOC_CHECK_']); sys.exit(3)"
    rc = memcheck.main(["malloc-check", "--log-dir", str(tmp_path), "--", sys.executable, "-c", code])
    result = json.loads(capsys.readouterr().out)
    assert rc == 1 and result["exit_code"] == 3 and result["checker"] == "malloc-check"
    assert (tmp_path / "stdout.txt").read_text().strip() == "3"  # the command's output is kept apart
    assert memcheck.main(["malloc-check"]) == 2
    assert "give the command" in capsys.readouterr().err
