import os
import tempfile

import pytest

# Keep compiled C libraries of the test run out of the user's cache.
os.environ.setdefault("KINEVERSE_CACHE_DIR", tempfile.mkdtemp(prefix="kineverse-test-cache-"))


@pytest.fixture
def tmp_cache(tmp_path, monkeypatch):
    """An empty C-code cache directory for one test."""
    monkeypatch.setenv("KINEVERSE_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"
