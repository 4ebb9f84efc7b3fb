"""nav2_msgs' NavigateToPose action, built here from registry wheels, for the action path's test.

There is no ``nav2_msgs`` wheel, but ROS 2 Kilted's interface generators are wheels
(the ``ros2-build`` extra: ament_cmake, rosidl_default_generators, catkin_pkg), so
tests/fixtures/nav2_msgs (NavigateToPose only, its fields as Nav2 Kilted defines
them) is built with CMake into an install prefix: C, C++ and Python type support,
Fast DDS's among them.  ``python -m tests.integration.nav2_msgs_build PREFIX``
builds it by hand; the test builds it into its own folder when it is not given one
(``OPPORTUNE_NAV2_MSGS``), or skips saying what is missing.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

SOURCE = Path(__file__).resolve().parents[1] / "fixtures" / "nav2_msgs"
PY = f"python{sys.version_info.major}.{sys.version_info.minor}"


def tools_missing() -> str:
    """What the build needs and this machine lacks ("" when nothing)."""
    missing = [what for what, ok in (
        ("cmake", shutil.which("cmake") is not None),
        ("a C compiler", shutil.which("cc") is not None or shutil.which("gcc") is not None),
        ("a C++ compiler", shutil.which("c++") is not None or shutil.which("g++") is not None),
        ("ament_cmake", (Path(sys.prefix) / "share" / "ament_cmake" / "cmake").is_dir()),
        ("rosidl_default_generators", (Path(sys.prefix) / "share" / "rosidl_default_generators").is_dir()),
        ("catkin_pkg", importlib.util.find_spec("catkin_pkg") is not None),
        ("ament_package", importlib.util.find_spec("ament_package") is not None),
    ) if not ok]  # fmt: skip
    if not missing:
        return ""
    return (f"building nav2_msgs here needs {', '.join(missing)} (pip install 'opportune[ros2,ros2-build]', "
            "and cmake with a C/C++ compiler)")  # fmt: skip


def environment_of(prefix: str | Path) -> dict[str, str]:
    """What a process needs to import nav2_msgs from ``prefix``, on top of its environment."""
    prefix = Path(prefix)
    joined = lambda name, path: os.pathsep.join([str(path), *filter(None, [os.environ.get(name, "")])])  # noqa: E731
    return {
        "PYTHONPATH": joined("PYTHONPATH", prefix / "lib" / PY / "site-packages"),
        "LD_LIBRARY_PATH": joined("LD_LIBRARY_PATH", prefix / "lib"),
        "AMENT_PREFIX_PATH": joined("AMENT_PREFIX_PATH", prefix) + os.pathsep + sys.prefix,
    }


def why_not(prefix: str | Path) -> str:
    """Why nav2_msgs' NavigateToPose does not import from ``prefix`` ("" when it does)."""
    if not prefix:
        return "no nav2_msgs prefix"
    probe = subprocess.run([sys.executable, "-c", "from nav2_msgs.action import NavigateToPose; NavigateToPose.Goal()"],
                           env={**os.environ, **environment_of(prefix)}, capture_output=True, text=True, timeout=60)  # fmt: skip
    return "" if probe.returncode == 0 else f"nav2_msgs from {prefix} does not import: {probe.stderr.strip()[-500:]}"


def build(prefix: Path, work: Path) -> str:
    """Build and install tests/fixtures/nav2_msgs into ``prefix`` (``work`` for the build);
    "" when it worked, else why not, with the build's last words."""
    missing = tools_missing()
    if missing:
        return missing
    work.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "AMENT_PREFIX_PATH": sys.prefix, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    steps = [
        ["cmake", str(SOURCE), f"-DCMAKE_PREFIX_PATH={sys.prefix}", f"-DCMAKE_INSTALL_PREFIX={prefix}",
         f"-DPython3_EXECUTABLE={sys.executable}", "-DBUILD_TESTING=OFF"],
        ["nice", "-n", "10", "cmake", "--build", ".", "-j", "2"],
        ["cmake", "--install", "."],
    ]  # fmt: skip
    for step in steps:
        done = subprocess.run(step, cwd=work, env=env, capture_output=True, text=True, timeout=900)
        if done.returncode != 0:
            return f"building nav2_msgs failed at {' '.join(step[:3])}: {(done.stdout + done.stderr).strip()[-1500:]}"
    return why_not(prefix)


if __name__ == "__main__":
    target = Path(sys.argv[1] if len(sys.argv) > 1 else "nav2_msgs-install").resolve()
    why = build(target, target.with_name(target.name + "-build"))
    print(why or f"nav2_msgs installed in {target}: OPPORTUNE_NAV2_MSGS={target}")
    sys.exit(1 if why else 0)
