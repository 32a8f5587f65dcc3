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


def pytest_addoption(parser):
    parser.addoption(
        "--fuzz-long",
        action="store_true",
        default=False,
        help="run the fuzz tests with many more examples (minutes; for reports, not CI)",
    )


@pytest.fixture
def fuzz_examples(request):
    """``fuzz_examples(ci, long)``: how many examples a fuzz test tries (``long`` with
    ``--fuzz-long``)."""
    long = request.config.getoption("--fuzz-long")
    return lambda ci, many: many if long else ci
