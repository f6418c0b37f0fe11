"""Settings every test process shares.

Starlette's TestClient sends `Host: testserver`. The service refuses Host names that are not
loopback while it listens on loopback (DNS rebinding, `ALEC_ALLOWED_HOSTS`); the in-process tests
name the TestClient's host as allowed. `tests/backend/test_hardening.py` checks the refusal with
settings that do not.
"""

from __future__ import annotations

import os

os.environ.setdefault("ALEC_ALLOWED_HOSTS", "testserver")
