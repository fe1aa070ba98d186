"""Run every benchmark in this folder (``make bench``); pass --quick for a short run.

Each ``bench_*.py`` prints its own figures; this only runs them one after another so
that the figures of one run sit side by side.
"""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path


def main(argv: list[str]) -> int:
    here = Path(__file__).resolve().parent
    failed = []
    for script in sorted(here.glob("bench_*.py")):
        print(f"\n=== {script.name} ===", flush=True)
        start = time.monotonic()
        result = subprocess.run([sys.executable, str(script), *argv])
        print(f"--- {script.name}: {time.monotonic() - start:.1f} s, exit {result.returncode}", flush=True)
        if result.returncode:
            failed.append(script.name)
    if failed:
        print(f"\nfailed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
