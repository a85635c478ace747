"""The package layout: no import cycles, ROS-free cores, no package on the simulator but
the runner and the analysis, and package.xml declaring every package it imports."""

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "package.xml").is_file())
#: Packages whose modules must not import rclpy or any ROS message package.
ROS_FREE = {"puma560_model", "arm_model", "ftc_common"}
#: Modules that are numerical cores inside the node packages (no ROS import).
CORES = {
    "puma_sim": {"plant"},
    "fault_injector": {"faults", "injector", "profiles"},
    "ftc_observers": {"nn_observer", "super_twisting", "diagnosis", "pipeline"},
    "ftc_controller": {"law", "trajectory", "joint_trajectory", "families"},
}
#: Only these may depend on the simulator.
MAY_USE_SIM = {"puma_sim", "ftc_analysis", "ftc_bringup"}
ROS_MODULES = {
    "rclpy",
    "sensor_msgs",
    "std_msgs",
    "std_srvs",
    "diagnostic_msgs",
    "trajectory_msgs",
    "rosgraph_msgs",
    "builtin_interfaces",
    "rcl_interfaces",
    "ament_index_python",
}


def imports_of(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports (also inside functions)."""
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.add(node.module.split(".")[0])
    return out


def package_imports(pkg: str) -> dict[str, set[str]]:
    return {p.stem: imports_of(p) for p in (SRC / pkg / pkg).glob("*.py")}


def declared(pkg: str, tests: bool = False) -> set[str]:
    """The dependencies in ``pkg``'s package.xml (with ``tests``, its test_depend too)."""
    xml = (SRC / pkg / "package.xml").read_text()
    kinds = "(?:exec_|build_|test_)?" if tests else "(?:exec_|build_)?"
    return set(re.findall(rf"<{kinds}depend>([^<]+)</", xml))


def internal_graph() -> dict[str, set[str]]:
    return {
        pkg: set().union(*package_imports(pkg).values()) & set(PACKAGES) - {pkg}
        for pkg in PACKAGES
    }


def test_no_cycles_between_packages():
    graph, state = internal_graph(), {}

    def visit(pkg, path):
        if state.get(pkg) == "done":
            return
        assert state.get(pkg) != "open", f"import cycle: {' -> '.join(path + [pkg])}"
        state[pkg] = "open"
        for dep in sorted(graph[pkg]):
            visit(dep, path + [pkg])
        state[pkg] = "done"

    for pkg in PACKAGES:
        visit(pkg, [])


@pytest.mark.parametrize("pkg", PACKAGES)
def test_no_cycles_between_modules_of_a_package(pkg):
    mods = {}
    for p in (SRC / pkg / pkg).glob("*.py"):
        tree = ast.parse(p.read_text())
        deps = set()
        for node in tree.body:  # module level only: function-level imports are deferred
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith(pkg):
                rest = node.module[len(pkg) :].lstrip(".")
                deps |= {rest} if rest else {a.name for a in node.names}
        mods[p.stem] = deps
    state = {}

    def visit(m, path):
        if m not in mods or state.get(m) == "done":
            return
        assert state.get(m) != "open", f"import cycle in {pkg}: {' -> '.join(path + [m])}"
        state[m] = "open"
        for d in sorted(mods[m]):
            visit(d, path + [m])
        state[m] = "done"

    for m in mods:
        visit(m, [])


@pytest.mark.parametrize("pkg", PACKAGES)
def test_only_the_runner_and_the_analysis_depend_on_the_simulator(pkg):
    if pkg in MAY_USE_SIM:
        return
    assert "puma_sim" not in internal_graph()[pkg]
    assert "puma_sim" not in declared(pkg)


def test_ros_free_packages_and_cores_import_no_ros():
    for pkg in ROS_FREE:
        for mod, names in package_imports(pkg).items():
            assert not names & ROS_MODULES, f"{pkg}.{mod} imports {names & ROS_MODULES}"
    for pkg, cores in CORES.items():
        mods = package_imports(pkg)
        for mod in cores:
            assert not mods[mod] & ROS_MODULES | {"ftc_ros"} & mods[mod], f"{pkg}.{mod}"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_declares_what_the_package_imports(pkg):
    uses = internal_graph()[pkg] | (set().union(*package_imports(pkg).values()) & ROS_MODULES)
    missing = uses - declared(pkg)
    assert not missing, f"{pkg}/package.xml does not declare {sorted(missing)}"


def test_every_pip_rosdep_key_is_defined_in_the_projects_rosdep_file():
    import yaml

    defined = set(yaml.safe_load((SRC.parent / "rosdep" / "ftc.yaml").read_text()))
    used = {key for pkg in PACKAGES for key in declared(pkg, tests=True) if key.endswith("-pip")}
    assert used <= defined, f"rosdep/ftc.yaml lacks {sorted(used - defined)}"
