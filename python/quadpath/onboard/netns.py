"""A private network namespace for multi-process LCM on one machine.

LCM's UDP multicast must stay on this machine (tests, demos, CI). :func:`netns_command` wraps a command so
it runs in a new user + network namespace whose only interface is loopback, with the multicast route on it;
:func:`reexec_in_private_netns` restarts the current Python program that way -- the equivalent of
``unshare -rn sh -c 'ip link set lo up; ip route add 224.0.0.0/4 dev lo; ...'``. Children inherit the
namespace. (An in-process unshare(2) is not an option: numpy's BLAS threads already exist by then, and the
kernel refuses a new user namespace to a multi-threaded process.)
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys

from ..errors import NetnsError  # noqa: F401 (raised here, named here too)

#: The LCM URL for loopback-only multicast (ttl=0: never leaves the host).
LOOPBACK_URL = "udpm://239.255.76.67:7667?ttl=0"
_ENV_FLAG = "QUADPATH_PRIVATE_NETNS"


def _tool(name: str, package: str) -> str:
    path = shutil.which(name) or next((p for p in (f"/usr/sbin/{name}", f"/usr/bin/{name}", f"/sbin/{name}")
                                       if os.path.exists(p)), None)
    if path is None:
        raise NetnsError(f"the `{name}` command is missing (Debian: apt-get install {package})")
    return path


def in_private_netns() -> bool:
    """True when this process runs in a quadpath private network namespace with loopback multicast up."""
    return os.environ.get(_ENV_FLAG) == "1"


def netns_command(args: list[str], url: str = LOOPBACK_URL) -> list[str]:
    """`args` wrapped to run in a fresh private network namespace with loopback multicast and
    ``LCM_DEFAULT_URL`` = `url`."""
    unshare = _tool("unshare", "util-linux")
    ip = _tool("ip", "iproute2")
    script = (f'{ip} link set lo up && {ip} route add 224.0.0.0/4 dev lo && '
              f'export {_ENV_FLAG}=1 LCM_DEFAULT_URL="$0" && exec "$@"')
    return [unshare, _unshare_flags(unshare), "sh", "-c", script, url, *args]


_FLAGS: list[str] = []


def _unshare_flags(unshare: str) -> str:
    # A network namespace alone (-n, needs CAP_SYS_ADMIN, e.g. root) keeps real-time scheduling possible
    # (SCHED_FIFO needs CAP_SYS_NICE in the initial user namespace); otherwise add a user namespace (-r),
    # which works unprivileged where user namespaces are enabled.
    if not _FLAGS:
        for flags in (["-n"] if os.geteuid() == 0 else []) + ["-rn"]:
            if subprocess.run([unshare, flags, "true"], capture_output=True).returncode == 0:
                _FLAGS.append(flags)
                break
        else:
            _FLAGS.append("-rn")  # fails later with the kernel's own message
    return _FLAGS[0]


def check_private_netns() -> None:
    """Raises NetnsError when user + network namespaces are not available here."""
    r = subprocess.run(netns_command(["true"]), capture_output=True, text=True)
    if r.returncode != 0:
        raise NetnsError(f"cannot create a private network namespace: {r.stderr.strip() or r.returncode} "
                         "(user namespaces disabled? Debian: sysctl kernel.unprivileged_userns_clone=1)")


def reexec_in_private_netns(url: str = LOOPBACK_URL) -> None:
    """Unless already inside one, replaces this process by the same Python command run in a private network
    namespace (never returns then). Raises NetnsError when namespaces are unavailable."""
    if in_private_netns():
        return
    check_private_netns()
    argv = list(getattr(sys, "orig_argv", [])) or [sys.executable, *sys.argv]
    argv[0] = sys.executable
    sys.stdout.flush()
    sys.stderr.flush()
    cmd = netns_command(argv, url)
    os.execv(cmd[0], cmd)
