"""The real CLI in a subprocess, and what a clean error looks like: for every test
file that drives commands."""

import os
import subprocess
import sys


def cli(*args, cwd=None, env=None, timeout=600):
    return subprocess.run(
        [sys.executable, "-m", "locustjump.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=dict(os.environ, PYTHONUNBUFFERED="1", **(env or {})),
        timeout=timeout,
    )


def assert_clean_error(res, *words):
    """Exit status 2 and one line on stderr, `locustjump: error: ...`, naming `words`."""
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.stderr
    assert lines[0].startswith("locustjump: error:")
    for w in words:
        assert w in lines[0], lines[0]
