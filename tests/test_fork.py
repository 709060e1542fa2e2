"""Rayon work must keep working in forked children (torch DataLoader workers) even when the
parent used the extension first: every binding runs its rayon work through pool::in_pool."""

import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent(
    """
    import os, numpy as np, roadgraph as rg
    img = np.zeros((64, 128, 128), np.uint8); img[:, :, 60:67] = 1
    rg.parse_batch(img, "fast"); rg.thin_batch(img); rg.synth.generate(256, seed=0)  # parent pools start
    pid = os.fork()
    if pid == 0:
        ok = all(g.num_nodes == 2 for g in rg.parse_batch(img, "fast"))
        ok &= int(rg.thin_batch(img).sum()) > 0
        ok &= len(rg.synth.generate(256, seed=1)) == 256
        ok &= len(rg.topology_labels(rg.parse_batch(img, "fast"))) == 64
        os._exit(0 if ok else 3)
    _, status = os.waitpid(pid, 0)
    print("child", os.waitstatus_to_exitcode(status))
    """
)


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs fork()")
def test_rayon_work_in_a_forked_child():
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().endswith("child 0"), r.stdout + r.stderr
