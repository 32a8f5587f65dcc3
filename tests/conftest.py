import os
import tempfile

import pytest

# Keep compiled C libraries of the test run out of the user's cache.
os.environ.setdefault("KINEVERSE_CACHE_DIR", tempfile.mkdtemp(prefix="kineverse-test-cache-"))
# MuJoCo picks its OpenGL backend when first imported, and a test file may import it before
# kineverse.sim sets this (GLFW without a display aborts the process when a renderer is made).
os.environ.setdefault("MUJOCO_GL", "egl")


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


@pytest.fixture
def served_world():
    """A model server of world ``"test"`` on a free 127.0.0.1 port and a client session
    with an operations client on it: ``(session, writer)``."""
    from kineverse.network import ModelServer, OperationsClient, free_endpoint, open_session

    endpoint = free_endpoint()
    server_session = open_session(listen=[endpoint])
    client_session = open_session(connect=[endpoint])
    server = ModelServer(server_session, "test")
    writer = OperationsClient(client_session, "test", timeout=10.0)
    try:
        yield client_session, writer
    finally:
        writer.close()
        server.close()
        client_session.close()
        server_session.close()
