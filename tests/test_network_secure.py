"""Who may write: mirrors accept updates only from the server they synced with; under the
secure configuration (TLS with client certificates, Zenoh access control) an
unauthorised peer can neither change the model nor forge updates. Real Zenoh sessions on
127.0.0.1, certificates made with openssl for the test."""

import json
import shutil
import subprocess
import time

import pytest
import zenoh

from kineverse.errors import KineverseError
from kineverse.model import Append, Path, Set
from kineverse.network import (
    PROTOCOL_VERSION,
    ModelClient,
    ModelServer,
    OperationsClient,
    open_session,
    secure_config,
)
from test_network import free_endpoint, net, wait_for  # noqa: F401 - the fixture


def forged_update(path, value, version):
    return json.dumps(
        {
            "v": PROTOCOL_VERSION,
            "version": version,
            "path": path,
            "deleted": False,
            "changed": [path],
            "snapshot": {
                "format": "kineverse.snapshot",
                "version": 1,
                "model_version": version,
                "root": path,
                "data": value,
                "exprs": {},
            },
        }
    )


def test_mirrors_ignore_updates_that_do_not_come_from_their_server(net):  # noqa: F811
    server, _, cs, endpoint, _ = net
    mirror = ModelClient(cs, "test")
    ops = OperationsClient(cs, "test")
    mirror.submit([Append("a", Set("a", 1))])
    forger = open_session(connect=[endpoint])
    try:
        v = server.model.version + 1
        removal = {"kind": "remove", "tag": "a"}
        ops_doc = {"v": PROTOCOL_VERSION, "version": v, "changes": [removal], "exprs": {}}

        # sent until the mirrors have seen it (not once after a fixed sleep): a new
        # session's puts reach only the subscribers it already knows of
        def forge():
            forger.put(server.keys.model(Path("a")), forged_update("a", 666, v))
            forger.put(server.keys.ops, json.dumps(ops_doc))
            return mirror.rejected >= 1 and ops.rejected >= 1

        assert wait_for(forge, timeout=30.0)
        assert mirror.get("a") == 1 and ops.model.tags == ["a"]
        assert mirror.server == server.zid
        mirror.submit([Append("b", Set("b", 2))])  # the real server's updates still apply
        assert mirror.get("b") == 2 and wait_for(lambda: ops.model.tags == ["a", "b"])
    finally:
        forger.close()
        ops.close()
        mirror.close()


# -- the secure configuration ------------------------------------------------------------------
NAMES = ("kineverse-server", "kineverse-writer", "kineverse-reader", "kineverse-rogue")


@pytest.fixture(scope="module")
def certificates(tmp_path_factory):
    if shutil.which("openssl") is None:  # pragma: no cover - .ci/run installs it
        pytest.fail("the secure-configuration tests need the openssl command")
    d = tmp_path_factory.mktemp("certs")

    def run(command):
        subprocess.run(
            ["openssl", *command.split()], cwd=d, check=True, capture_output=True, timeout=60
        )

    run(
        "req -x509 -newkey rsa:2048 -nodes -keyout ca.key -out ca.pem -days 2 "
        "-subj /CN=kineverse-test-ca"
    )
    (d / "ext.cnf").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    for n in NAMES:
        run(f"req -newkey rsa:2048 -nodes -keyout {n}.key -out {n}.csr -subj /CN={n}")
        run(
            f"x509 -req -in {n}.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out {n}.pem "
            "-days 2 -extfile ext.cnf"
        )
    return d


@pytest.fixture
def secured(certificates):
    port = free_endpoint().rsplit(":", 1)[1]
    endpoint = f"tls/localhost:{port}"

    def config(role, name, **kwargs):
        return secure_config(
            role,
            world="safe",
            endpoint=endpoint,
            ca=certificates / "ca.pem",
            certificate=certificates / f"{name}.pem",
            key=certificates / f"{name}.key",
            **kwargs,
        )

    server_session = open_session(
        config=config(
            "server", "kineverse-server", writers=["kineverse-writer"], readers=["kineverse-reader"]
        )
    )
    server = ModelServer(server_session, "safe")
    sessions = {n: open_session(config=config("client", n)) for n in NAMES[1:]}
    yield server, sessions, config
    server.close()
    for s in sessions.values():
        s.close()
    server_session.close()


def test_under_the_secure_configuration_only_writers_change_and_nobody_forges(secured):
    server, sessions, _ = secured
    writer = ModelClient(sessions["kineverse-writer"], "safe", timeout=10.0)
    reader = ModelClient(sessions["kineverse-reader"], "safe", timeout=10.0)
    ops = OperationsClient(sessions["kineverse-reader"], "safe", timeout=10.0)
    writer.submit([Append("a", Set("a", 1))])
    assert wait_for(lambda: reader.get("a") == 1 if reader.has("a") else False)
    reader.timeout = 1.5
    with pytest.raises(KineverseError, match="no server answered"):  # the router drops it
        reader.submit([Append("evil", Set("a", 666))])
    assert server.model.tags == ["a"]
    # forged updates, by a reader and by a writer, even with a source naming a publisher
    v = server.model.version + 1
    for name in ("kineverse-reader", "kineverse-writer"):
        session = sessions[name]
        publisher = session.declare_publisher(server.keys.model(Path("a")))
        publisher.put(forged_update("a", 666, v), source_info=zenoh.SourceInfo(publisher.id, 1))
        session.put(
            server.keys.ops,
            json.dumps({"v": PROTOCOL_VERSION, "version": v, "changes": [], "exprs": {}}),
        )
        publisher.undeclare()
    time.sleep(1.0)  # (nothing may arrive: a bounded wait for what must not happen)
    assert reader.get("a") == 1 and writer.get("a") == 1 and ops.model.tags == ["a"]
    # a certificate the server's access control does not name reads nothing
    rogue = sessions["kineverse-rogue"]
    with pytest.raises(KineverseError, match="no server answered"):
        ModelClient(rogue, "safe", timeout=1.5)
    writer.submit([Append("b", Set("b", 2))])  # the world carries on
    assert wait_for(lambda: reader.has("b") and ops.model.tags == ["a", "b"])
    for c in (ops, reader, writer):
        c.close()


def test_a_peer_without_a_certificate_cannot_connect(secured, certificates):
    _, _, config = secured
    plain = config("client", "kineverse-writer")
    del plain["transport"]["link"]["tls"]["connect_certificate"]
    del plain["transport"]["link"]["tls"]["connect_private_key"]
    with pytest.raises(Exception, match="connect"):
        open_session(config=plain)


def test_kineverse_secure_config_writes_files_zenoh_opens(certificates, tmp_path, capsys):
    from kineverse.cli import main

    port = free_endpoint().rsplit(":", 1)[1]
    common = ["--world", "files", "--endpoint", f"tls/localhost:{port}"]
    common += ["--ca", str(certificates / "ca.pem")]
    server_file, client_file = tmp_path / "server.json5", tmp_path / "client.json5"
    server_args = ["--cert", str(certificates / "kineverse-server.pem")]
    server_args += ["--key", str(certificates / "kineverse-server.key")]
    server_args += ["--writer", "kineverse-writer", "--out", str(server_file)]
    assert main(["secure-config", "server", *common, *server_args]) == 0
    client_args = ["--cert", str(certificates / "kineverse-writer.pem")]
    client_args += ["--key", str(certificates / "kineverse-writer.key")]
    assert main(["secure-config", "client", *common, *client_args]) == 0
    client_file.write_text(capsys.readouterr().out)
    server_session = open_session(config_file=str(server_file))
    server = ModelServer(server_session, "files")
    client_session = open_session(config_file=str(client_file))
    try:
        writer = ModelClient(client_session, "files", timeout=10.0)
        writer.submit([Append("a", Set("a", 1))])
        assert server.model.get("a") == 1
        writer.close()
    finally:
        server.close()
        client_session.close()
        server_session.close()
