import pytest

from fingerplan.geometry.spectrum import spectrum_part
from fingerplan.model import Settings


@pytest.fixture(scope="session")
def small_family(tmp_path_factory):
    """Five spectrum parts written as STL files."""
    folder = tmp_path_factory.mktemp("family")
    paths = []
    for family, size in (
        ("spherical", 4),
        ("cylindrical", 3),
        ("hollow", 5),
        ("mushroom", 4),
        ("flat", 2),
    ):
        mesh = spectrum_part(family, size)
        path = folder / f"{family}-{size}.stl"
        mesh.export(path)
        paths.append(path)
    return paths


@pytest.fixture(scope="session")
def quick():
    return Settings(time_limit=20, top_grasps=6)


@pytest.fixture(scope="session")
def small_plan(small_family, quick):
    from fingerplan.family import plan_family

    return plan_family(small_family, "schunk-egl-90", "wbk-paper", quick)


@pytest.fixture(scope="session")
def two_family(tmp_path_factory):
    """Five spectrum parts that need two configurations with the EGL 90 (STL files)."""
    folder = tmp_path_factory.mktemp("two")
    paths = []
    for family, size in (
        ("spherical", 7),
        ("cylindrical", 6),
        ("flat", 3),
        ("mushroom", 5),
        ("mushroom", 1),
    ):
        path = folder / f"{family}-{size}.stl"
        spectrum_part(family, size).export(path)
        paths.append(path)
    return paths


@pytest.fixture(scope="session")
def two_plan(two_family):
    from fingerplan.family import plan_family

    return plan_family(
        two_family, "schunk-egl-90", "wbk-paper", Settings(time_limit=10), setup_front=True
    )
