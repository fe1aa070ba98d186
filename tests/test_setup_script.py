"""`make setup` explains a missing prerequisite in one sentence instead of failing later."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from helpers import REPO


def _run_setup_with(tools: dict[str, str], tmp_path: Path) -> subprocess.CompletedProcess:
    """Run scripts/setup.sh with a PATH holding only ``tools`` (name -> real path)."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for name, target in tools.items():
        (bin_dir / name).symlink_to(target)
    return subprocess.run(["/bin/bash", str(REPO / "scripts/setup.sh")], env={"PATH": str(bin_dir)},
                          capture_output=True, text=True, timeout=60)


def _base_python() -> str:
    # The interpreter the venv was made from: it has venv and ensurepip.
    candidate = Path(sys._base_executable)
    return str(candidate.resolve())


def test_missing_cmake_is_one_clear_sentence(tmp_path):
    result = _run_setup_with({"python3": _base_python(), "uname": shutil.which("uname")}, tmp_path)
    assert result.returncode == 1
    assert result.stderr.strip() == ("make setup: cmake not found: install CMake 3.16 or newer "
                                     "(for example 'apt-get install cmake').")
    assert not (tmp_path / ".venv").exists()


def test_missing_compiler_is_one_clear_sentence(tmp_path):
    result = _run_setup_with({"python3": _base_python(), "uname": shutil.which("uname"),
                              "cmake": shutil.which("cmake")}, tmp_path)
    assert result.returncode == 1
    assert result.stderr.strip().startswith("make setup: no C compiler found: install gcc")
    assert len(result.stderr.strip().splitlines()) == 1


def test_missing_python_is_one_clear_sentence(tmp_path):
    result = _run_setup_with({"uname": shutil.which("uname")}, tmp_path)
    assert result.returncode == 1
    assert result.stderr.strip().startswith("make setup: no Python found: install Python 3.11")


def test_too_old_a_python_is_named(tmp_path):
    fake = tmp_path / "python3"
    fake.write_text("#!/bin/sh\n"
                    "case \"$*\" in *version_info*) exit 1;; *-V*) echo 'Python 3.8.10';; esac\n")
    fake.chmod(0o755)
    result = subprocess.run(["/bin/bash", str(REPO / "scripts/setup.sh")],
                            env={"PATH": f"{tmp_path}:/usr/bin:/bin", "PYTHON": str(fake)},
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert "is Python 3.8.10; the ros-jazzy-* wheels need CPython 3.10 to 3.13" in result.stderr
