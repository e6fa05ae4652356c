"""The one mesh resolver: a URDF copied anywhere still finds example-robot-data's meshes;
ROS_PACKAGE_PATH packages are found; nothing outside the model folder and the package roots
is ever read."""

import shutil

import pytest
from example_robot_data import robots_loader

from flexmm.errors import ModelError
from flexmm.model.meshes import resolve_mesh
from flexmm.model.urdf_check import check_urdf
from flexmm.model.urdf_reader import read_urdf


@pytest.mark.parametrize("robot", ["panda", "ur10", "kinova", "z1"])
def test_a_copied_example_robot_data_urdf_finds_every_mesh(tmp_path, robot):
    source = robots_loader.ROBOTS[robot]().df_path
    copy = tmp_path / "elsewhere" / "robot.urdf"
    copy.parent.mkdir()
    shutil.copy(source, copy)
    check_urdf(copy, warn=False)  # checks every mesh: raises if one does not resolve
    links = read_urdf(copy, warn=False).links
    meshes = [
        item.geometry.mesh.filename
        for link in links
        for item in [*link.visuals, *link.collisions]
        if item.geometry is not None and item.geometry.mesh is not None
    ]
    assert meshes
    for name in meshes:
        assert resolve_mesh(name, copy).is_file()


def _package(tmp_path):
    root = tmp_path / "ros"
    (root / "my_pkg" / "meshes").mkdir(parents=True)
    (root / "my_pkg" / "meshes" / "box.stl").write_text("solid box\nendsolid box\n")
    (tmp_path / "secret.stl").write_text("solid s\nendsolid s\n")
    urdf = tmp_path / "model" / "robot.urdf"
    urdf.parent.mkdir()
    urdf.write_text("<robot name='r'><link name='a'/></robot>")
    return root, urdf


def test_ros_package_path_packages_resolve_only_when_set(tmp_path, monkeypatch):
    root, urdf = _package(tmp_path)
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    with pytest.raises(ModelError, match=r"package 'my_pkg'.*ROS_PACKAGE_PATH"):
        resolve_mesh("package://my_pkg/meshes/box.stl", urdf)
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(root))
    assert (
        resolve_mesh("package://my_pkg/meshes/box.stl", urdf)
        == (root / "my_pkg" / "meshes" / "box.stl").resolve()
    )


@pytest.mark.parametrize(
    "name",
    [
        "package://my_pkg/../../secret.stl",
        "../secret.stl",
        "file:///etc/passwd",
        "http://example.com/box.stl",
    ],
)
def test_nothing_outside_the_model_folder_and_packages_is_read(tmp_path, monkeypatch, name):
    root, urdf = _package(tmp_path)
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(root))
    with pytest.raises(ModelError, match=r"outside|not read"):
        resolve_mesh(name, urdf)


def test_a_symbolic_link_out_of_the_folder_is_refused(tmp_path):
    _, urdf = _package(tmp_path)
    (urdf.parent / "escape.stl").symlink_to(tmp_path / "secret.stl")
    with pytest.raises(ModelError, match="outside"):
        resolve_mesh("escape.stl", urdf)
