"""Settings every test process shares.

Starlette's TestClient sends `Host: testserver`. The service refuses Host names that are not
loopback while it listens on loopback (DNS rebinding, `ALEC_ALLOWED_HOSTS`); the in-process tests
name the TestClient's host as allowed. `tests/backend/test_hardening.py` checks the refusal with
settings that do not.

Ray reads its local-only switch and its authentication mode once, at import, and `RayExecutor`
sets them before it imports Ray to start its own loopback head (`backend.ray_node`). A test
process imports Ray once for all its tests, so it takes the same settings from the start, with one
token for the session: any in-process test may then start a loopback head, whatever ran before.
`tests/backend/test_ray_local_head.py` checks the executor's own path in a real `alec serve`.
"""

from __future__ import annotations

import atexit
import os
import secrets
import shutil
import tempfile
from pathlib import Path

os.environ.setdefault("ALEC_ALLOWED_HOSTS", "testserver")

if "RAY_AUTH_TOKEN_PATH" not in os.environ:
    _token_dir = Path(tempfile.mkdtemp(prefix="alec-test-ray-token-"))
    atexit.register(shutil.rmtree, _token_dir, ignore_errors=True)
    (_token_dir / "auth_token").write_text(secrets.token_hex(32))
    os.environ["RAY_AUTH_TOKEN_PATH"] = str(_token_dir / "auth_token")
os.environ.setdefault("RAY_AUTH_MODE", "token")
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
