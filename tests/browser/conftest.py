"""The viewer's browser tests run in `make test-viewer` alone, which sets PACKHUNT_BROWSER_TESTS=1: they need Debian's
chromium and Playwright, so `make test`, `make test-all` and CI do not collect them (as tests/test_clients.py needs
.venv-clients)."""

import os

collect_ignore_glob = [] if os.environ.get("PACKHUNT_BROWSER_TESTS") == "1" else ["test_*.py"]
