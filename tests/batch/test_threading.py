"""The batched engine and numba's process-wide threading layer."""

from __future__ import annotations

import os
import subprocess
import sys


def test_importing_the_batch_engine_leaves_numbas_threading_layer_alone():
    """Importing ``situated.batch`` picks no threading layer; its first parallel run picks the work queue."""
    code = (
        "import numba, situated.batch, situated.batch._kernel as k;"
        " print(numba.config.THREADING_LAYER);"
        " k.prefer_workqueue(); print(numba.config.THREADING_LAYER)"
    )
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_THREADING_LAYER"}
    out = subprocess.run(  # noqa: S603 - our own interpreter and code
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.split() == ["default", "workqueue"]
