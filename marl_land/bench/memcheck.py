"""Run a command under a memory checker and say what it found: valgrind's memcheck, glibc's malloc checks.

``python benchmarks/memcheck.py CHECKER [--log-dir DIR] -- COMMAND ...`` (:func:`main`) runs ``COMMAND``
(typically a harness of :mod:`marl_land.bench.frames` or :mod:`marl_land.bench.soak`, through
``marl-land bench ...``) with the checker set up for a Python process, and prints one JSON object:
``checker``, ``command``, ``exit_code`` (negative: the signal that killed it), ``errors`` (valgrind: the
count of each kind of report that the suppressions left, e.g. ``"Invalid write of size 4"``), ``logs`` and
``wall_s``.

Checkers (:func:`checker_setup`):

* ``malloc-check``: glibc's own checks. ``MALLOC_CHECK_=3`` makes ``free`` and ``realloc`` verify the chunk
  they get (and abort with a message naming the corruption, instead of crashing later somewhere else);
  ``MALLOC_PERTURB_`` fills freed memory with a byte (and allocated memory with its complement), so that
  a use after free reads garbage at once. Since glibc 2.34 these need ``libc_malloc_debug.so.0``
  preloaded, which is done here where it exists. Nearly native speed: a whole run fits.
* ``valgrind``: memcheck on every native library of the process (no undefined-value tracking: its Python
  false positives bury the rest), with ``PYTHONMALLOC=malloc`` so that every Python object is a
  malloc'd block valgrind watches, ``marl_land/bench/valgrind.supp`` for the tool's known false positives, and
  ``--smc-check=all-non-file`` for Mesa's JIT-compiled shaders. 50-100x slower: one episode is minutes.
  Worker processes that the command spawns are followed (``--trace-children=yes``), each to its own log.
* ``race``: Mesa llvmpipe's fence race, caught in the act (``native/llvmpipe_race.c``, compiled here with
  the system's C compiler and preloaded): every llvmpipe rasterizer thread pauses before it releases a
  mutex, and a block freed while it holds such a mutex is reported (``errors``: ``"freed while a llvmpipe
  thread still writes to it"``). Native speed.

``--amplify`` preloads the same pause into ``malloc-check`` or ``valgrind`` runs (without the check of
``free``, which valgrind does itself), so that a race that needs a loaded machine shows in a short run.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "CHECKERS",
    "MALLOC_DEBUG_LIBS",
    "build_race_library",
    "checker_setup",
    "main",
    "run",
    "valgrind_errors",
]

CHECKERS = ("malloc-check", "valgrind", "race")
RACE_SOURCE = Path(__file__).resolve().with_name("native") / "llvmpipe_race.c"
"""The llvmpipe race amplifier and detector (C, built on demand by :func:`build_race_library`)."""
RACE_REPORT = "freed while a llvmpipe thread still writes to it"
VALGRIND_AMPLIFY_NS = 20_000_000
"""The rasterizer threads' pause before releasing a mutex under valgrind with ``--amplify``, ns."""
MALLOC_DEBUG_LIBS = (
    "/lib/x86_64-linux-gnu/libc_malloc_debug.so.0",
    "/lib/aarch64-linux-gnu/libc_malloc_debug.so.0",
    "/usr/lib64/libc_malloc_debug.so.0",
    "/lib64/libc_malloc_debug.so.0",
)
"""Where distributions put glibc's malloc debugging library (glibc >= 2.34)."""
PERTURB_BYTE = 165
SUPPRESSIONS = Path(__file__).resolve().with_name("valgrind.supp")
"""The suppressions of valgrind's known false positives in a Python process (shipped beside this module)."""
_REPORT = re.compile(
    r"^==\d+== (Invalid (?:read|write|free\(\) / delete / delete\[\] / realloc\(\))(?: of size \d+)?|"
    r"Mismatched free\(\) / delete / delete \[\]|Source and destination overlap in \w+|"
    r"Syscall param [^\n]* points to unaddressable byte\(s\)|Process terminating with default action of \w+|"
    r"Jump to the invalid address stated on the next line)"
)


def _malloc_debug_lib() -> str | None:
    return next((p for p in MALLOC_DEBUG_LIBS if os.path.exists(p)), None)


def build_race_library(out_dir: Path, report_frees: bool) -> Path:
    """Compile :data:`RACE_SOURCE` into ``out_dir`` (with ``-DREPORT_FREES``: also check ``free``).

    :raises ValueError: no C compiler (``cc``, ``gcc``) here, or the build failed.
    """
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise ValueError("memcheck: the race checker needs a C compiler (cc or gcc) to build its library")
    out = Path(out_dir) / ("libllvmpipe_race_check.so" if report_frees else "libllvmpipe_race_amplify.so")
    flags = ["-DREPORT_FREES"] if report_frees else []
    res = subprocess.run(
        [
            compiler,
            "-shared",
            "-fPIC",
            "-O1",
            "-g",
            *flags,
            "-o",
            str(out),
            str(RACE_SOURCE),
            "-ldl",
            "-lpthread",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    if res.returncode != 0:
        raise ValueError(f"memcheck: building {RACE_SOURCE.name} failed: {res.stderr.strip()[:300]}")
    return out


def _preload(env: dict[str, str], library: str) -> None:
    env["LD_PRELOAD"] = " ".join(filter(None, [library, env.get("LD_PRELOAD", "")]))


def checker_setup(checker: str, log_dir: Path, amplify: bool = False) -> tuple[list[str], dict[str, str]]:
    """The command prefix and the environment that run a command under ``checker``.

    :param checker: one of :data:`CHECKERS`.
    :param log_dir: where the checker's logs (and the race library) go (valgrind: one
        ``valgrind.<pid>.log`` per process).
    :param amplify: also preload the llvmpipe race amplifier (``malloc-check``, ``valgrind``).
    :raises ValueError: an unknown checker, or one that is not installed here.
    """
    env = dict(os.environ)
    if checker == "race":
        _preload(env, str(build_race_library(log_dir, report_frees=True)))
        return [], env
    if amplify:
        _preload(env, str(build_race_library(log_dir, report_frees=False)))
        if checker == "valgrind":
            # Under valgrind the drawing thread runs some 50x slower: it needs a longer pause of the
            # rasterizer thread to reach the fence's free inside the window (20 ms instead of 0.2 ms).
            env.setdefault("AMPLIFY_NS", str(VALGRIND_AMPLIFY_NS))
    if checker == "malloc-check":
        env["MALLOC_CHECK_"] = "3"
        env["MALLOC_PERTURB_"] = str(PERTURB_BYTE)
        lib = _malloc_debug_lib()
        if lib is not None:  # glibc >= 2.34: the checks live in this library
            _preload(env, lib)
        return [], env
    if checker == "valgrind":
        valgrind = shutil.which("valgrind")
        if valgrind is None:
            raise ValueError("memcheck: valgrind is not installed (apt-get install valgrind)")
        env["PYTHONMALLOC"] = "malloc"
        prefix = [
            valgrind, "--tool=memcheck", "--undef-value-errors=no", "--leak-check=no", "--num-callers=40",
            "--smc-check=all-non-file", "--fair-sched=yes", "--trace-children=yes",
            f"--suppressions={SUPPRESSIONS}",
            f"--log-file={log_dir / 'valgrind.%p.log'}",
        ]  # fmt: skip
        return prefix, env
    raise ValueError(f"memcheck: checker must be one of {', '.join(CHECKERS)}, got {checker!r}")


def valgrind_errors(log_dir: Path) -> dict[str, int]:
    """Reports per kind over every valgrind log in ``log_dir`` (what the suppressions left)."""
    counts: dict[str, int] = {}
    for log in sorted(log_dir.glob("valgrind.*.log")):
        for line in log.read_text(encoding="utf-8", errors="replace").splitlines():
            m = _REPORT.match(line)
            if m:
                counts[m.group(1)] = counts.get(m.group(1), 0) + 1
    return counts


def run(
    checker: str, command: Sequence[str], log_dir: Path | None = None, amplify: bool = False
) -> dict[str, Any]:
    """Run ``command`` under ``checker``; the figures of the module docstring. The command's standard
    output and error go to ``stdout.txt`` and ``stderr.txt`` in the log directory (``race`` scans the
    latter for its reports), so that this prints nothing but its figures."""
    if not command:
        raise ValueError("memcheck: give the command to check after `--`")
    logs = Path(log_dir) if log_dir is not None else Path(tempfile.mkdtemp(prefix="marl_land-memcheck-"))
    logs.mkdir(parents=True, exist_ok=True)
    prefix, env = checker_setup(checker, logs, amplify)
    t0 = time.perf_counter()
    with (
        open(logs / "stdout.txt", "w", encoding="utf-8") as out_file,
        open(logs / "stderr.txt", "w", encoding="utf-8") as err_file,
    ):
        proc = subprocess.run([*prefix, *command], env=env, stdout=out_file, stderr=err_file, check=False)
    out: dict[str, Any] = {
        "checker": checker,
        "amplify": amplify or checker == "race",
        "command": list(command),
        "exit_code": proc.returncode,
        "wall_s": round(time.perf_counter() - t0, 1),
        "logs": str(logs),
    }
    if checker == "valgrind":
        out["errors"] = valgrind_errors(logs)
    elif checker == "race":
        text = (logs / "stderr.txt").read_text(encoding="utf-8", errors="replace")
        n = sum(1 for line in text.splitlines() if line.startswith("RACE: "))
        out["errors"] = {RACE_REPORT: n} if n else {}
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``memcheck.py CHECKER [--log-dir DIR] -- COMMAND ...``: exit 0 when the command exited 0 and the
    checker reported nothing, 1 otherwise, 2 for a usage error."""
    argv = list(sys.argv[1:] if argv is None else argv)
    # The command is everything after the first `--` (argparse's REMAINDER would swallow the options too).
    cut = argv.index("--") if "--" in argv else len(argv)
    own, command = argv[:cut], argv[cut + 1 :]
    parser = argparse.ArgumentParser(
        prog="memcheck.py", usage="memcheck.py CHECKER [--log-dir DIR] -- COMMAND ...", description=__doc__
    )
    parser.add_argument("checker", choices=CHECKERS)
    parser.add_argument("--log-dir", help="the checker's logs (default: a new temporary directory)")
    parser.add_argument("--amplify", action="store_true", help="preload the llvmpipe race amplifier")
    args = parser.parse_args(own)
    try:
        result = run(args.checker, command, Path(args.log_dir) if args.log_dir else None, args.amplify)
    except ValueError as exc:
        print(f"memcheck: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=2))
    return 0 if result["exit_code"] == 0 and not result.get("errors") else 1
