"""The research pages and the README's tables are built from benchmarks/results: never stale."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_docs_are_built_from_the_committed_results():
    check = subprocess.run([sys.executable, str(ROOT / "docs" / "build.py"), "--check"], capture_output=True, text=True)
    assert check.returncode == 0, check.stdout + check.stderr


def test_the_readme_stays_short_enough_to_read():
    assert len((ROOT / "README.md").read_text().splitlines()) <= 300
