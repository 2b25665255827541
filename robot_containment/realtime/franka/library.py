"""pylibfranka, imported only when a Franka is used, and its errors as one line naming the address.

pylibfranka (Franka's Python bindings, with libfranka inside) and franky-sim (a simulated FR3
speaking the same protocol) are the optional extra ``[franka]``: importing robot_containment never
imports them, and building a `FrankaArm` without them raises `RobotInterfaceError` with the pip
command. Every failure of the library is turned into one line that names the robot's address and
what to do (`interface_error`): nothing listening there, an address that does not resolve, a
robot system of another version, no realtime kernel, a lost connection or a motion the robot
aborted.
"""

from __future__ import annotations

import importlib
import ipaddress
from types import ModuleType
from typing import Any, Literal

from ... import validate
from ...errors import RobotInterfaceError
from .scheduling import Scheduling

INSTALL = "pip install 'robot_containment[franka]'"
"""The command that installs the optional dependencies of the Franka backend."""

Realtime = Literal["ignore", "enforce"]
REALTIME: tuple[Realtime, ...] = ("ignore", "enforce")
"""libfranka's realtime options: run without realtime scheduling (simulators), or require it (a real robot)."""


def simulated_hint(address: str) -> str:
    """How to serve `address` with a simulated FR3 on this machine, or "" where none can (not loopback)."""
    try:
        loopback = ipaddress.ip_address(address).is_loopback
    except ValueError:
        loopback = False
    return f", or start a simulated one there: robot-containment franka-sim --addresses {address}" if loopback else ""


def import_module(name: str, purpose: str) -> ModuleType:
    """Import an optional dependency of the Franka backend, or say in one line how to install it.

    Args:
        name: The module ("pylibfranka" or "franky_sim").
        purpose: What it is needed for, for the message.

    Raises:
        RobotInterfaceError: The module cannot be imported.
    """
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        raise RobotInterfaceError(f"{purpose} needs the optional package '{name}' ({exc.msg}); install it with {INSTALL}",
                                  key=name) from exc


def pylibfranka() -> ModuleType:
    """The pylibfranka module (see `import_module`)."""
    return import_module("pylibfranka", "a Franka arm over libfranka")


def check_address(address: Any) -> str:
    """The robot's address as a non-empty string without spaces (an IP address or a host name).

    Raises:
        ConfigurationError: It is not one.
    """
    text = validate.string(address, "address")
    if not text or text != text.strip() or " " in text:
        raise validate.invalid("address", f"{validate.show(address)} is not an address; give the robot's IP address, "
                                          "e.g. '172.16.0.2', or '127.0.0.2' for a simulated robot", address)
    return text


def ipv4(value: Any, key: str = "address") -> str:
    """An IPv4 address in its usual form ("127.0.0.2"): what a robot's address in a file must be.

    Raises:
        ConfigurationError: Not a string holding an IPv4 address (keyed `key`).
    """
    try:
        address = ipaddress.IPv4Address(validate.string(value, key).strip())
    except (ipaddress.AddressValueError, ValueError):
        raise validate.invalid(key, f"{validate.show(value)} is not an IPv4 address; give the robot's address, e.g. "
                                    "\"172.16.0.2\", or \"127.0.0.2\" for a simulated robot (robot-containment "
                                    "franka-sim)", value) from None
    if address.is_unspecified or address.is_multicast or address == ipaddress.IPv4Address("255.255.255.255"):
        raise validate.invalid(key, f"{address} names no one robot (it is a wildcard, multicast or broadcast address); "
                                    "give the robot's own address, e.g. \"172.16.0.2\"", value)
    return str(address)


def interface_error(address: str, exc: BaseException, during: str) -> RobotInterfaceError:
    """`exc` raised by libfranka as one line naming `address`, what failed and the fix.

    Args:
        address: The robot's address.
        exc: The library's exception (NetworkException, ControlException, ...).
        during: What was being done ("connecting", "at t = 1.234 s", ...).

    Returns:
        The `RobotInterfaceError` to raise (its `data` holds `address` and the library's message).
    """
    text = " ".join(str(exc).split()).removeprefix("libfranka: ")
    kind = type(exc).__name__
    where = f"robot at {address}"
    if "refused" in text:
        fix = (f"nothing accepts libfranka's connection there ({text}); check the address, enable FCI in Desk on a real "
               f"robot{simulated_hint(address)}")
    elif "Host not found" in text or "resolve" in text:
        fix = "the address does not resolve; give the robot's IP address, e.g. 172.16.0.2 (127.0.0.2 for a simulated one)"
    elif "ncompatible" in text:
        fix = (f"the robot's system speaks another libfranka version ({text}); install the pylibfranka release that "
               "matches the robot's system version")
    elif kind == "RealtimeException":
        fix = (f"{text}; run on a realtime (PREEMPT_RT) kernel, or set realtime = \"ignore\" (FrankaArm(..., "
               "realtime=\"ignore\") from Python) to run without realtime scheduling (the cycle is then not guaranteed)")
    elif kind == "NetworkException":
        fix = (f"the connection was lost {during} ({text}); check the cable and the robot, or that the simulated "
               "robot's server is still running")
    elif kind in ("ControlException", "CommandException"):
        fix = (f"the robot refused or aborted the motion {during} ({text}); clear the robot's error "
               "(automatic_error_recovery or Desk) and check the torques and speeds the controller asks for")
    else:
        fix = f"libfranka failed {during} ({kind}: {text})"
    return RobotInterfaceError(f"{where}: {fix}", key="address", value=address, address=address, library_error=text)


def connect(address: str, realtime: Realtime = "ignore") -> tuple[Any, Scheduling]:
    """A `pylibfranka.Robot` connected to `address`, and the calling thread's scheduling from
    before the connection (`scheduling.py`: libfranka raises it to SCHED_FIFO). With "ignore" it
    is restored at once; with "enforce" the caller restores it when done with the robot.

    Args:
        address: The robot's IP address or host name.
        realtime: "ignore" (run without realtime scheduling, e.g. on a simulated robot) or
            "enforce" (libfranka's default on a real robot: fails without a realtime kernel).

    Raises:
        ConfigurationError: A bad address or realtime option.
        RobotInterfaceError: pylibfranka is missing or the robot cannot be reached (one line).
    """
    address = check_address(address)
    mode = validate.choice(realtime, "realtime", REALTIME)
    library = pylibfranka()
    config = library.RealtimeConfig.kIgnore if mode == "ignore" else library.RealtimeConfig.kEnforce
    before = Scheduling.of_thread()
    try:
        robot = library.Robot(address, config)
    except (RuntimeError, library.FrankaException) as exc:
        raise interface_error(address, exc, "while connecting") from exc
    finally:
        if mode == "ignore":
            before.restore()
    return robot, before
