"""Bad URDF input gives UrdfError naming the element, never a raw Python error (issue 17, 9)."""

import warnings

import pytest

from kineverse.errors import UrdfError
from kineverse.kinematics import load_urdf, parse_urdf
from kineverse.model import Create, Model

ROBOT = """<robot name="r">
  <link name="a"><inertial><mass value="1"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="b"/><link name="c"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
    <safety_controller soft_lower_limit="-0.5" soft_upper_limit="0.5" k_position="1"/></joint>
  <joint name="j2" type="prismatic"><parent link="b"/><child link="c"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>
</robot>"""


def loads_unchanged(source, match, **kwargs):
    """``source`` is rejected with a UrdfError matching ``match``; the model is untouched."""
    m = Model()
    m.append("keep", Create("keep", 1))
    before = (m.operations, m.data)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        with pytest.raises(UrdfError, match=match) as info:
            load_urdf(m, source, **kwargs)
    assert (m.operations, m.data) == before
    return info.value


def test_the_reference_robot_loads():
    m = Model()
    load_urdf(m, ROBOT)
    assert m.bounds(__import__("kineverse.math").math.Position("r/joints/j1")) == (-0.5, 0.5)


WRONG = [
    (
        'velocity="1"/>\n    <safety',
        'velocity="-5"/>\n    <safety',
        r"joint 'j1' <limit>.*velocity",
    ),
    (
        'effort="1" velocity="1"/>\n    <safety',
        'effort="-1" velocity="1"/>\n    <safety',
        r"joint 'j1' <limit>.*effort",
    ),
    ('soft_lower_limit="-0.5"', 'soft_lower_limit="0.7"', r"joint 'j1' <safety_controller>"),
    ('<mass value="1"/>', '<mass value="-1"/>', r"link 'a' <inertial>.*mass"),
    ('ixx="1"', 'ixx="-1"', r"link 'a' <inertial>.*inerti"),
    ('izz="1"', 'izz="-0.001"', r"link 'a' <inertial> <inertia>: izz"),
    ('ixy="0"', 'ixy="5"', None),  # not positive semi-definite, but TIAGo's URDF has such
    ('lower="-1" upper="1" effort', 'lower="-1_000" upper="1" effort', r"joint 'j1' <limit> lower"),
    ('<axis xyz="0 0 1"/>', '<axis xyz="0x1 0 1"/>', r"joint 'j1' <axis xyz>"),
    ('<axis xyz="0 0 1"/>', '<axis xyz="1e308 1e308 1e308"/>', None),  # fine: normalised
    ('<axis xyz="0 0 1"/>', '<axis xyz="1e-320 0 0"/>', r"joint 'j1' <axis xyz>"),
    ('<mass value="1"/>', '<mass value="infinity"/>', r"link 'a' <inertial> <mass> value"),
    # digits other than ASCII ones were read as numbers ('١' is 1 to Python's float)
    ('<mass value="1"/>', '<mass value="\u0661"/>', r"link 'a' <inertial> <mass> value"),
    ('<axis xyz="0 0 1"/>', '<axis xyz="0 0 \uff11"/>', r"joint 'j1' <axis xyz>"),
    # only XML's white space separates numbers (not a no-break or an em space)
    ('<axis xyz="0 0 1"/>', '<axis xyz="0\u00a00 1"/>', r"joint 'j1' <axis xyz>"),
    ('<axis xyz="0 0 1"/>', '<axis xyz="0 0 1\u2003"/>', r"joint 'j1' <axis xyz>"),
]


@pytest.mark.parametrize("old,new,match", WRONG)
def test_inputs_that_were_accepted_but_wrong_are_rejected(old, new, match):
    assert old in ROBOT
    text = ROBOT.replace(old, new)
    if match is None:
        load_urdf(Model(), text)
        return
    error = loads_unchanged(text, match)
    assert error.element is not None and error.element.split()[0] in ("joint", "link")


def mesh_robot(filename, scale="1 1 1", tag="collision"):
    return ROBOT.replace(
        '<link name="b"/>',
        f'<link name="b"><{tag}><geometry><mesh filename="{filename}" scale="{scale}"/>'
        f"</geometry></{tag}></link>",
    )


def test_a_mesh_scale_of_zero_is_rejected(tmp_path):
    mesh = tmp_path / "m.stl"
    mesh.write_text("solid x\nendsolid x\n")
    load_urdf(Model(), mesh_robot(str(mesh), "1 -1 1"))  # mirroring is fine
    loads_unchanged(mesh_robot(str(mesh), "1 0 1"), r"link 'b' <collision> 0.*scale")


def test_a_mesh_filename_longer_than_a_file_name_may_be_is_a_urdf_error():
    for tag in ("collision", "visual"):
        error = loads_unchanged(
            mesh_robot("x" * 300 + ".stl", tag=tag), "link 'b'", strict_meshes=True
        )
        assert "not found" in str(error) or "too long" in str(error)


MIMIC = """<robot name="m">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="src" type="{kind}"><parent link="a"/><child link="b"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="copy" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/><mimic joint="src"/></joint>
</robot>"""


@pytest.mark.parametrize("kind", ["fixed", "planar", "floating"])
def test_a_mimic_of_a_joint_without_one_position_is_rejected(kind):
    loads_unchanged(MIMIC.format(kind=kind), r"joint 'copy' <mimic>.*'src'")


@pytest.mark.parametrize("kind", ["fixed", "planar", "floating"])
def test_a_mimic_tag_on_a_joint_without_one_position_is_ignored_with_a_warning(kind):
    text = MIMIC.format(kind="revolute").replace(
        '<joint name="copy" type="revolute">', f'<joint name="copy" type="{kind}">'
    )
    m = Model()
    with pytest.warns(RuntimeWarning, match=r"joint 'copy': <mimic> on a .* ignored"):
        load_urdf(m, text)
    assert m.has("m/joints/copy")


def test_mimic_of_a_revolute_joint_still_works():
    m = Model()
    load_urdf(m, MIMIC.format(kind="revolute"))
    assert m.get("m/joints/copy").mimic is not None


def mimic_chain(n, multiplier="2", offset="0.5", cycle=False):
    """Joints j1..j{n-1} on a star, each j{i} (i > 1) mimicking j{i-1}."""
    out = ['<robot name="m"><link name="l0"/>']
    for i in range(1, n):
        target = f"j{n - 1}" if cycle and i == 1 else f"j{i - 1}" if i > 1 else None
        mimic = (
            ""
            if target is None
            else (f'<mimic joint="{target}" multiplier="{multiplier}" offset="{offset}"/>')
        )
        out.append(
            f'<link name="l{i}"/><joint name="j{i}" type="revolute"><parent link="l0"/>'
            f'<child link="l{i}"/><axis xyz="0 0 1"/>'
            f'<limit lower="-1" upper="1" effort="1" velocity="1"/>{mimic}</joint>'
        )
    return "".join(out) + "</robot>"


def test_mimic_chains_compose_to_the_independent_joint():
    m = Model()
    load_urdf(m, mimic_chain(5))  # j4 = 2·j3 + 0.5 = 2·(2·(2·j1 + 0.5) + 0.5) + 0.5
    mimic = m.get("m/joints/j4").mimic
    assert (mimic.joint, mimic.multiplier, mimic.offset) == ("m/joints/j1", 8.0, 3.5)
    assert m.get("m/joints/j2").mimic.offset == 0.5


def test_mimic_cycles_are_rejected():
    loads_unchanged(mimic_chain(4, cycle=True), r"mimic joints form a cycle")


def test_a_long_mimic_chain_loads():
    """Each joint of a mimic chain is resolved once (it was O(n²): 8,000 links 12.7 s)."""
    m = Model()
    load_urdf(m, mimic_chain(3000, multiplier="1", offset="0"))
    assert m.get("m/joints/j2999").mimic.joint == "m/joints/j1"


# -- documents: encodings, BOMs and file names ---------------------------------------------------
def test_a_string_with_a_bom_longer_than_a_file_name_is_read_as_xml():
    text = "\ufeff" + ROBOT
    assert len(text) > 255
    m = Model()
    load_urdf(m, text)
    assert m.has("r/joints/j1")


def test_a_file_with_a_bom_loads(tmp_path):
    path = tmp_path / "r.urdf"
    path.write_bytes(b"\xef\xbb\xbf" + ROBOT.encode())
    load_urdf(Model(), path)


def test_a_file_that_is_not_utf8_is_a_urdf_error(tmp_path):
    path = tmp_path / "r.urdf"
    path.write_bytes(ROBOT.replace('name="r"', 'name="r\xe9"').encode("latin-1"))
    error = loads_unchanged(path, "UTF-8")
    assert error.element == "document"


@pytest.mark.parametrize("encoding", ["ISO-8859-1", "UTF-16", "windows-1252"])
def test_an_xml_encoding_other_than_utf8_is_a_urdf_error(tmp_path, encoding):
    text = f'<?xml version="1.0" encoding="{encoding}"?>\n' + ROBOT
    loads_unchanged(text, f"encoding.*{encoding}")
    path = tmp_path / "r.urdf"
    path.write_bytes(text.encode("utf-16" if encoding == "UTF-16" else "latin-1"))
    loads_unchanged(path, "UTF-8|encoding")


def test_an_utf8_declaration_is_fine(tmp_path):
    text = '<?xml version="1.0" encoding="utf-8"?>\n' + ROBOT
    load_urdf(Model(), text)
    path = tmp_path / "r.urdf"
    path.write_text(text, encoding="utf-8")
    load_urdf(Model(), path)


def test_a_path_longer_than_a_file_name_is_a_urdf_error():
    loads_unchanged("y" * 300 + ".urdf", "no such URDF file")


def test_parse_urdf_of_bytes_reads_utf8():
    robot = parse_urdf(ROBOT.encode())
    assert robot.name == "r"


# -- mesh URIs outside the packages ---------------------------------------------------------------
@pytest.fixture
def package(tmp_path, monkeypatch):
    """A package 'pkg' with meshes/m.stl, found through the packages map; a secret file
    beside it and a symbolic link in the package that points at the secret."""
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    root = tmp_path / "ws" / "pkg"
    (root / "meshes").mkdir(parents=True)
    (root / "meshes" / "m.stl").write_text("solid m\nendsolid m\n")
    secret = tmp_path / "secret.stl"
    secret.write_text("solid s\nendsolid s\n")
    (root / "meshes" / "link.stl").symlink_to(secret)
    return root, secret


OUTSIDE = [
    "/etc/passwd",
    "../../../../../../../../etc/passwd",
    "file:///etc/shadow",
    "package:///etc/passwd",
    "package://pkg/../../secret.stl",
    "package://pkg/meshes/link.stl",  # a symbolic link out of the package
    "package://etc/passwd",  # 'etc' found as a directory beside an ancestor
]


@pytest.mark.parametrize("uri", OUTSIDE)
def test_confined_loading_rejects_meshes_outside_the_packages(package, uri):
    root, _ = package
    text = mesh_robot(uri)
    error = loads_unchanged(
        text,
        "outside|not found",
        packages={"pkg": root},
        confine_meshes=True,
        base_dir=root / "urdf",
    )
    assert error.element == "link 'b' <collision> 0"


def test_confined_loading_accepts_meshes_inside_the_packages(package):
    root, _ = package
    m = Model()
    load_urdf(
        m, mesh_robot("package://pkg/meshes/m.stl"), packages={"pkg": root}, confine_meshes=True
    )
    mesh = m.get("r/links/b").collisions[0].geometry
    assert mesh.filename == str((root / "meshes" / "m.stl").resolve())


def test_local_loading_still_reads_the_users_own_files(package):
    _, secret = package
    m = Model()
    load_urdf(m, mesh_robot(str(secret)))
    assert m.get("r/links/b").collisions[0].geometry.filename == str(secret)


def test_the_confined_resolver_names_the_uri_and_the_roots(package):
    from kineverse.kinematics import PackageResolver

    root, secret = package
    r = PackageResolver({"pkg": root}, confined=True)
    assert r.resolve("package://pkg/meshes/m.stl").is_file()
    for uri in OUTSIDE:
        if uri in ("package:///etc/passwd", "package://etc/passwd"):
            assert r.resolve(uri) is None  # not under a root, no package 'etc' here
            continue
        with pytest.raises(UrdfError, match="outside"):
            r.resolve(uri)
    assert PackageResolver({"pkg": root}).resolve(str(secret)) == secret  # unconfined


def test_meshes_of_a_model_from_the_network_resolve_inside_the_local_packages(package):
    """A received model's mesh filenames are claims of the peer: confine_meshes re-resolves
    them from their URIs here, and refuses what lies outside the packages."""
    from kineverse.errors import GeometryError
    from kineverse.kinematics import Mesh, RigidBody, Shape, confine_meshes
    from kineverse.model import Path, Set

    root, _ = package
    peer = Model()
    forged = Mesh("/etc/shadow", uri="package://pkg/meshes/m.stl")
    peer.append("b", Create(Path("body"), RigidBody(collisions=(Shape(forged),))))
    peer.append("n", Create(Path("n"), 1))
    received = Model.load(__import__("json").loads(__import__("json").dumps(peer.save())))
    from kineverse.kinematics import PackageResolver

    local = PackageResolver({"pkg": root})
    data = confine_meshes(received.data, local)
    assert data["body"].collisions[0].geometry.filename == str(root / "meshes" / "m.stl")
    assert data["n"] is received.data["n"]
    received.append("bad", Set(Path("body"), RigidBody(visuals=(Shape(Mesh("/etc/passwd")),))))
    with pytest.raises(GeometryError, match=r"body/visuals/0/geometry.*outside"):
        confine_meshes(received.data, local)


def test_every_urdf_of_example_robot_data_still_loads():
    """The stricter checks reject no real robot (TIAGo's inertias are not positive
    semi-definite, iCub has ixx = -5e-20, Talos has mimic tags on fixed joints)."""
    from robots import ERD

    files = sorted(ERD.rglob("*.urdf"))
    assert len(files) > 50
    empty = [p for p in files if b"<link" not in p.read_bytes()]  # ur3.urdf: a stub
    assert [p.name for p in empty] == ["ur3.urdf"]
    for path in files:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            if path in empty:  # no links: an error, as check_urdf says
                with pytest.raises(UrdfError, match="defines no links"):
                    load_urdf(Model(), path, prefix="r")
            else:
                load_urdf(Model(), path, prefix="r")


def test_the_urdf_benchmark_runs_on_small_settings():
    """bench/urdf_bench.py on small trees (the figures are not asserted: timing)."""
    import json
    import pathlib
    import subprocess
    import sys

    bench = pathlib.Path(__file__).resolve().parents[1] / "bench" / "urdf_bench.py"
    out = subprocess.run(
        [sys.executable, str(bench), "--json", "--sizes", "20", "40", "--varied", "--chain"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    result = json.loads(out)
    assert set(result["links"]) == {"20", "40"} and "exponent" in result
    assert set(result["chain"]) == {"40"} and result["varied"] is True
    out = subprocess.run(
        [sys.executable, str(bench), "--json", "--sizes", "20", "40", "--mimic"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert json.loads(out)["mimic"] is True
    assert set(result["links"]["40"]) == {
        "bytes",
        "kineverse",
        "pinocchio_s",
        "pinocchio_cpu_s",
        "elementtree_s",
        "elementtree_cpu_s",
    }
    assert "pinocchio_s" in result["chain"]["40"]
    assert result["links"]["40"]["kineverse"]["total_cpu_s"] > 0
