"""The Ray backend against a real local Ray head, inside a private network namespace.

Ray binds to the machine's primary interface address, not to loopback, so the
head runs inside `unshare --net` with only loopback up: there Ray uses 127.0.0.1
and no test traffic can leave the machine. This test re-runs tests/ray_inner.py
in such a namespace, so CI and a developer get the same isolation.
"""

import os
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
    env = dict(os.environ, LOCUSTJUMP_RAY_TMP=str(tmp_path), PYTHONUNBUFFERED="1")
    cmd = f"ip link set lo up && exec {sys.executable} -m pytest -q -p no:cacheprovider {HERE / 'ray_inner.py'}"
    res = subprocess.run(["unshare", "--net", "bash", "-c", cmd], capture_output=True, text=True, env=env, timeout=900)
    print(res.stdout[-4000:], res.stderr[-2000:])
    assert res.returncode == 0, res.stdout[-4000:]
    assert " passed" in res.stdout and "failed" not in res.stdout
