"""The Tello's network, made of Linux namespaces: the twin at 192.168.10.1, its client beside it.

djitellopy binds ports 8889 and 8890 on every local address and sends to ``(192.168.10.1, 8889)``, so the
twin cannot share its client's network stack. Without privileges (``unshare -rn``: a user namespace in which
this user is root, with a network namespace of its own) the twin gets a namespace holding only a loopback
and one end of a veth pair, ``tello0`` = :data:`TWIN_IP`/24; the client command runs in a second network
namespace (``unshare -n`` from inside the first) holding only a loopback and the other end, ``client0`` =
:data:`CLIENT_IP`/24. Neither namespace has a route anywhere else: no packet of a session leaves the two.

Layout::

    host namespace (untouched)
      └─ marl-land tello  ── unshare -rn ─►  twin namespace: lo, tello0 192.168.10.1
                                               └─ unshare -n ─►  client namespace: lo, client0 192.168.10.2
                                                                   └─ COMMAND (e.g. python my_script.py)

The client side's first step is this module run as ``python -m marl_land.tello.netns client READY_FD
GO_FD``, followed by ``--`` and the command: it waits until its interface has been handed over, configures
it and replaces itself with the command (``exec``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from collections.abc import Sequence

TWIN_IP = "192.168.10.1"
CLIENT_IP = "192.168.10.2"
TWIN_IF = "tello0"
CLIENT_IF = "client0"
PREFIX = 24
ENV_FLAG = "MARL_LAND_TELLO_NETNS"
"""Set to ``1`` in the twin's namespace (so that the CLI does not unshare twice)."""


def ip_tool() -> str:
    """The ``ip`` program (iproute2): on PATH, else ``/usr/sbin/ip``."""
    found = shutil.which("ip") or ("/usr/sbin/ip" if os.path.exists("/usr/sbin/ip") else None)
    if found is None:
        raise ValueError("the Tello twin needs iproute2's `ip` (apt-get install iproute2)")
    return found


def _ip(*args: str) -> None:
    result = subprocess.run([ip_tool(), *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {result.stderr.strip()}")


def interfaces() -> list[str]:
    """The network interfaces of this process's network namespace (``ip -o link``; not ``/sys``, which
    shows the namespace that mounted it)."""
    out = subprocess.run([ip_tool(), "-o", "link", "show"], capture_output=True, text=True, check=True).stdout
    return [line.split(":")[1].strip().split("@")[0] for line in out.splitlines() if line.strip()]


def in_twin_namespace() -> bool:
    """Whether this process runs inside a twin namespace made by :func:`reexec_in_namespace`."""
    return os.environ.get(ENV_FLAG) == "1"


def check_available() -> None:
    """Raise ``ValueError`` (one line) if unprivileged user + network namespaces cannot be made here."""
    unshare = shutil.which("unshare")
    if unshare is None:
        raise ValueError("the Tello twin needs util-linux's `unshare` for its network namespace")
    ip_tool()
    result = subprocess.run([unshare, "-rn", "true"], capture_output=True, text=True)
    if result.returncode != 0:
        raise ValueError(
            "cannot create a network namespace for the Tello twin (`unshare -rn` failed: "
            f"{result.stderr.strip() or result.returncode}); unprivileged user namespaces may be disabled "
            "(sysctl kernel.unprivileged_userns_clone / user.max_user_namespaces)"
        )


def reexec_in_namespace(argv: Sequence[str]) -> None:
    """Replace this process by ``python -m marl_land.cli ARGV`` inside a new user + network namespace."""
    env = {**os.environ, ENV_FLAG: "1"}
    os.execvpe("unshare", ["unshare", "-rn", "--", sys.executable, "-m", "marl_land.cli", *argv], env)


def setup_twin_side() -> None:
    """In the twin's namespace: loopback up, the veth pair made, ``tello0`` = :data:`TWIN_IP` up."""
    _ip("link", "set", "lo", "up")
    _ip("link", "add", TWIN_IF, "type", "veth", "peer", "name", CLIENT_IF)
    _ip("addr", "add", f"{TWIN_IP}/{PREFIX}", "dev", TWIN_IF)
    _ip("link", "set", TWIN_IF, "up")


def start_client(command: Sequence[str], env: dict[str, str] | None = None) -> subprocess.Popen:
    """Start ``command`` in a new network namespace beside the twin's, holding ``client0`` =
    :data:`CLIENT_IP`; returns once the interface is handed over (the command then starts)."""
    ready_r, ready_w = os.pipe()
    go_r, go_w = os.pipe()
    argv = [
        "unshare", "-n", "--", sys.executable, "-m", "marl_land.tello.netns", "client",
        str(ready_w), str(go_r), "--", *command,
    ]  # fmt: skip
    proc = subprocess.Popen(argv, pass_fds=(ready_w, go_r), env=env)
    os.close(ready_w)
    os.close(go_r)
    try:
        if os.read(ready_r, 1) != b"r":
            raise RuntimeError("the client namespace did not start")
        _ip("link", "set", CLIENT_IF, "netns", str(proc.pid))
        os.write(go_w, b"g")
    except BaseException:
        proc.kill()
        raise
    finally:
        os.close(ready_r)
        os.close(go_w)
    return proc


def _client_main(ready_fd: int, go_fd: int, command: list[str]) -> None:
    os.write(ready_fd, b"r")
    os.close(ready_fd)
    if os.read(go_fd, 1) != b"g":
        sys.exit("marl-land tello: the twin did not hand over the client's interface")
    os.close(go_fd)
    _ip("link", "set", "lo", "up")
    _ip("addr", "add", f"{CLIENT_IP}/{PREFIX}", "dev", CLIENT_IF)
    _ip("link", "set", CLIENT_IF, "up")
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        state = subprocess.run([ip_tool(), "-o", "link", "show", CLIENT_IF], capture_output=True, text=True)
        if "LOWER_UP" in state.stdout:
            break
        time.sleep(0.01)
    os.execvp(command[0], command)


if __name__ == "__main__":
    if len(sys.argv) < 6 or sys.argv[1] != "client" or sys.argv[4] != "--":
        sys.exit("usage: python -m marl_land.tello.netns client READY_FD GO_FD -- COMMAND ...")
    _client_main(int(sys.argv[2]), int(sys.argv[3]), sys.argv[5:])
