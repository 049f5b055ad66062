"""A real ROS 1 master for tests: ``rosmaster --core`` on 127.0.0.1 on a free port.

Import the fixture into a test module (``from ros_fixtures import roscore``); it yields a
:class:`RosMaster` whose ``env`` (ROS_MASTER_URI, ROS_IP, ROS_HOME, ...) is what every ROS subprocess
of the test must run with, and ``igv_ros(...)`` / ``start_igv_ros(...)`` run ``igv ros ...`` with it.
Tests skip (with the reason) when Debian's ROS packages are not installed.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import xmlrpc.client
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
IGV = Path(sys.executable).with_name("igv")


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now (the kernel picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def require_ros() -> None:
    """Skips the calling test when rosmaster or rospy (Debian's python3-rospy) is missing."""
    if shutil.which("rosmaster") is None:
        pytest.skip("rosmaster not installed (apt-get install ros-core python3-rospy)")
    from igv.ros.system import ensure_rospy

    try:
        ensure_rospy()
    except RuntimeError as exc:
        pytest.skip(str(exc))


@dataclass
class RosMaster:
    uri: str
    port: int
    home: Path
    env: dict[str, str]
    process: subprocess.Popen

    def igv_ros(self, *args: str, timeout: float = 120.0, **kwargs) -> subprocess.CompletedProcess:
        """Runs ``igv ros ARGS`` against this master to completion (stdout/stderr captured as text)."""
        return subprocess.run(
            [str(IGV), "ros", *args],
            env=self.env,
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=timeout,
            **kwargs,
        )

    def start_igv_ros(self, *args: str, log: Path) -> subprocess.Popen:
        """Starts ``igv ros ARGS`` against this master in the background, stdout+stderr to ``log``."""
        handle = log.open("w")
        try:
            return subprocess.Popen(
                [str(IGV), "ros", *args],
                env=self.env,
                cwd=REPO,
                stdout=handle,
                stderr=subprocess.STDOUT,
                preexec_fn=sigint_restored,
            )
        finally:
            handle.close()  # the child keeps its own descriptor

    def answers(self) -> bool:
        """True when the master answers an XML-RPC getPid."""
        try:
            code, _, _ = xmlrpc.client.ServerProxy(self.uri).getPid("/igv_test")
        except (OSError, xmlrpc.client.Error):
            return False
        return code == 1


def ros_env(port: int, home: Path) -> dict[str, str]:
    """The environment of every process talking to the test master (nothing leaks to ~/.ros)."""
    env = dict(os.environ)
    env.update(
        {
            "ROS_MASTER_URI": f"http://127.0.0.1:{port}",
            "ROS_IP": "127.0.0.1",
            "ROS_HOSTNAME": "127.0.0.1",
            "ROS_HOME": str(home),
            "ROS_LOG_DIR": str(home / "log"),
            "HF_HUB_OFFLINE": "1",
            "TRANSFORMERS_OFFLINE": "1",
            "PYTHONUNBUFFERED": "1",
        }
    )
    return env


def sigint_restored() -> None:
    """``preexec_fn`` of every process :func:`stop` may interrupt: a background job of a non-interactive
    shell (``make test &``, some CI runners) starts with SIGINT ignored, a child inherits that, and a
    Python child (rosmaster, rospy nodes) then never installs its KeyboardInterrupt handler, so SIGINT
    would only end it at the kill after ``stop``'s whole timeout."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def stop(process: subprocess.Popen, timeout: float = 120.0) -> None:
    """SIGINT (rospy shuts down cleanly), then SIGKILL if it does not exit.

    The wait is only an upper bound for a hung process: on a loaded machine a node finishing its current
    step and shutting rospy down has taken more than 10 s, and a kill then failed tests that had passed."""
    if process.poll() is not None:
        return
    process.send_signal(signal.SIGINT)
    try:
        process.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(timeout=timeout)


def start_master(home: Path, startup_timeout: float = 30.0) -> RosMaster:
    """Starts ``rosmaster --core`` on a free port and waits until it answers."""
    home.mkdir(parents=True, exist_ok=True)
    last_error = ""
    for _ in range(3):  # the free port can be taken between picking and binding; pick again
        port = free_port()
        env = ros_env(port, home)
        log = (home / f"rosmaster_{port}.log").open("w")
        process = subprocess.Popen(
            ["rosmaster", "--core", "-p", str(port)],
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
            preexec_fn=sigint_restored,
        )
        log.close()
        master = RosMaster(env["ROS_MASTER_URI"], port, home, env, process)
        deadline = time.monotonic() + startup_timeout
        while time.monotonic() < deadline and process.poll() is None:
            if master.answers():
                return master
            time.sleep(0.1)
        stop(process)
        last_error = (home / f"rosmaster_{port}.log").read_text()[-2000:]
    raise RuntimeError(f"rosmaster did not answer on 127.0.0.1 within {startup_timeout} s:\n{last_error}")


@pytest.fixture
def roscore(tmp_path: Path) -> Iterator[RosMaster]:
    """A fresh master per test on a free port; killed after the test."""
    require_ros()
    master = start_master(tmp_path / "ros_home")
    try:
        yield master
    finally:
        stop(master.process)
