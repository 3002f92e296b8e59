"""Runs one cbtools command over every log of the hostile corpus, in one process.

    python corpus_worker.py CASES.json RESULTS.json

CASES.json: [{"id": str, "argv": [...], "cwd": str, "output": str | null}]. Each case runs
`cbtools.cli.main(argv)` (the real error boundary) with stderr captured and a time limit;
the result records the exit code, stderr and whether an exception escaped the boundary
(a traceback a user would see). One process per command keeps the corpus test fast: the
imports are paid once, not once per log.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import sys
import traceback

LIMIT_S = int(os.environ.get("CBTOOLS_CORPUS_LIMIT_S", "60"))


class Hang(Exception):
    pass


def _alarm(signum, frame):
    raise Hang(f"still running after {LIMIT_S} s")


def run_case(case: dict) -> dict:
    from cbtools.cli import main

    err, out = io.StringIO(), io.StringIO()
    code, escaped = 0, ""
    os.chdir(case["cwd"])
    signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(LIMIT_S)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            try:
                main(case["argv"])
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except Hang as exc:
        code, escaped = -1, f"hang: {exc}"
    except BaseException:  # noqa: BLE001 - any escape is what the test reports
        code, escaped = -2, traceback.format_exc()
    finally:
        signal.alarm(0)
    return {"id": case["id"], "code": code, "stderr": err.getvalue(), "stdout": out.getvalue(),
            "escaped": escaped}


def main() -> None:
    with open(sys.argv[1]) as f:
        cases = json.load(f)
    results = [run_case(c) for c in cases]
    with open(sys.argv[2], "w") as f:
        json.dump(results, f)


if __name__ == "__main__":
    main()
