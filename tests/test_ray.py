"""The Ray backend against a real local Ray head, inside a private network namespace.

Ray binds to the machine's primary interface address, not to loopback, so the
head runs inside `unshare --net` with only loopback up: there Ray uses 127.0.0.1
and no test traffic can leave the machine. This test re-runs tests/ray_inner.py
in such a namespace, so CI and a developer get the same isolation.
"""

import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


def _can_unshare() -> bool:
    if not shutil.which("unshare") or not shutil.which("ip"):
        return False
    return subprocess.run(["unshare", "--net", "true"], capture_output=True).returncode == 0


@pytest.mark.skipif(pytest.importorskip("ray", reason="pip install 'locustjump[ray]'") is None, reason="no ray")
@pytest.mark.skipif(not _can_unshare(), reason="needs root for unshare --net (CI runs as root)")
def test_ray_backend_in_a_private_network_namespace(tmp_path):
    """The tests run in reverse order, so that none can lean on what the one before it
    in the file left behind (run directly, ray_inner.py goes in file order; one pass
    here, not both, keeps a minute off the suite)."""
    env = dict(os.environ, LOCUSTJUMP_RAY_TMP=str(tmp_path), PYTHONUNBUFFERED="1")
    inner = str(HERE / "ray_inner.py")
    ids = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "--collect-only", "-p", "no:cacheprovider", inner],
        capture_output=True,
        text=True,
        cwd=HERE.parent,
        timeout=300,
    ).stdout.split()
    ids = [i for i in ids if "::" in i]
    assert len(ids) >= 5, ids
    ids.reverse()
    cmd = f"ip link set lo up && exec {sys.executable} -m pytest -q -p no:cacheprovider " + " ".join(
        map(shlex.quote, ids)
    )
    res = subprocess.run(
        ["unshare", "--net", "bash", "-c", cmd], capture_output=True, text=True, env=env, cwd=HERE.parent, timeout=900
    )
    print(res.stdout[-4000:], res.stderr[-2000:])
    assert res.returncode == 0, res.stdout[-4000:]
    assert f"{len(ids)} passed" in res.stdout and "failed" not in res.stdout
