"""The optional extra: the package and the command import without pylibfranka and franky-sim, and using a
Franka without them is one line with the pip command; libfranka's failures become one line naming the
robot's address and the fix."""

import subprocess
import sys

import pytest
from helpers import one_error_line

from robot_containment.errors import ConfigurationError, RobotInterfaceError
from robot_containment.realtime.franka.library import INSTALL, check_address, interface_error

WITHOUT_EXTRA = "import sys\nsys.modules['pylibfranka'] = None\nsys.modules['franky_sim'] = None\n"


def run_without_extra(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", WITHOUT_EXTRA + code], capture_output=True, text=True, timeout=120)


@pytest.mark.slow
def test_without_the_extra_the_package_imports_and_a_franka_is_one_line_with_the_pip_command():
    done = run_without_extra(
        "import robot_containment.realtime.franka as franka\n"
        "from robot_containment.cli import build_parser\nbuild_parser()\n"
        "for make in (lambda: franka.FrankaArm('127.0.0.2'), franka.fr3_urdf):\n"
        "    try:\n        make()\n    except Exception as exc:\n        print(type(exc).__name__, exc)\n")
    assert done.returncode == 0, done.stderr
    arm, urdf = done.stdout.splitlines()
    assert arm.startswith("RobotInterfaceError a Franka arm over libfranka needs the optional package 'pylibfranka'")
    assert urdf.startswith("ModelError the default Franka model is franky-sim's FR3 URDF and franky-sim is not installed")
    assert arm.endswith(f"install it with {INSTALL}") and INSTALL in urdf


@pytest.mark.slow
def test_without_the_extra_the_command_says_what_to_install():
    done = run_without_extra("from robot_containment.cli import main\nsys.exit(main(['franka-sim', '--robots', '1']))\n")
    assert done.returncode == 2
    line = one_error_line(done.stderr)
    assert line.startswith("error: simulated Frankas needs the optional package 'franky_sim'") and INSTALL in line


class NetworkException(RuntimeError):
    pass


class ControlException(RuntimeError):
    pass


class RealtimeException(RuntimeError):
    pass


@pytest.mark.parametrize("exc, during, expected", [
    (NetworkException("libfranka: Connection to FCI refused. Please install FCI feature or enable FCI mode in Desk."),
     "while connecting", "nothing accepts libfranka's connection there"),
    (NetworkException("libfranka: Connection error: Host not found"), "while connecting", "the address does not resolve"),
    (NetworkException("libfranka: Incompatible library version (server version: 9, library version: 10)"),
     "while connecting", "speaks another libfranka version"),
    (RealtimeException("libfranka: Running kernel does not have realtime capabilities."), "while connecting",
     'set realtime = "ignore" (FrankaArm(..., realtime="ignore") from Python)'),
    (NetworkException("libfranka: UDP receive: Timeout"), "at t = 1.234 s",
     "the connection was lost at t = 1.234 s (UDP receive: Timeout)"),
    (ControlException("libfranka: Motion aborted by reflex! [\"joint_velocity_violation\"]"), "at t = 2.000 s",
     "the robot refused or aborted the motion at t = 2.000 s"),
])
def test_library_errors_become_one_line_naming_the_address(exc, during, expected):
    error = interface_error("172.16.0.2", exc, during)
    text = str(error)
    assert text.startswith("robot at 172.16.0.2: ") and expected in text and "\n" not in text
    assert error.data["address"] == "172.16.0.2" and "libfranka: " not in error.data["library_error"]


@pytest.mark.parametrize("address", ["", " 127.0.0.2", "127.0.0.2 ", "a b", 127, None])
def test_a_bad_address_is_refused(address):
    with pytest.raises(ConfigurationError, match="address"):
        check_address(address)


def test_an_unknown_library_failure_keeps_its_type_and_text():
    text = str(interface_error("127.0.0.2", ValueError("odd"), "while connecting"))
    assert text == "robot at 127.0.0.2: libfranka failed while connecting (ValueError: odd)"
    assert isinstance(interface_error("127.0.0.2", ValueError("odd"), "x"), RobotInterfaceError)
