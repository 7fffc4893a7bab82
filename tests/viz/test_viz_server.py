"""The meshcat server listens on loopback only, and says clearly when it cannot start."""

from __future__ import annotations

import contextlib
import os
import socket

import pytest

from armlaws.viz.server import LOOPBACK, ViewerUnavailable, start_server

LOOPBACK_IPS = {"127.0.0.1", "::1"}


def _socket_inodes(pid) -> set:
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        with contextlib.suppress(OSError):
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
            if target.startswith("socket:["):
                inodes.add(target[len("socket:["):-1])
    return inodes


def _decode(hex_ip: str) -> str:
    raw = bytes.fromhex(hex_ip)
    # /proc/net prints each 32-bit word in host (little-endian) order
    raw = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
    return socket.inet_ntop(socket.AF_INET if len(raw) == 4 else socket.AF_INET6, raw)


def listening(pid) -> set:
    """(ip, port) of the TCP sockets process ``pid`` listens on, from /proc/net/tcp{,6}."""
    inodes = _socket_inodes(pid)
    out = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        with open(table) as f:
            next(f)
            for line in f:
                fields = line.split()
                local, state, inode = fields[1], fields[3], fields[9]
                if state == "0A" and inode in inodes:  # 0A: LISTEN
                    ip, port = local.split(":")
                    out.add((_decode(ip), int(port, 16)))
    return out


def descendants(pid) -> list:
    """pid and every process below it (from /proc/*/stat)."""
    children = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            with contextlib.suppress(OSError), open(f"/proc/{entry}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
                children.setdefault(ppid, []).append(int(entry))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += children.get(p, [])
    return out


needs_proc = pytest.mark.skipif(not os.path.exists("/proc/net/tcp"),
                                reason="listening sockets are read from Linux /proc/net")


@needs_proc
def test_server_listens_on_loopback_only():
    with start_server() as server:
        addresses = listening(server.process.pid)
        web_port = int(server.web_url.rsplit(":", 1)[1].split("/")[0])
        zmq_port = int(server.zmq_url.rsplit(":", 1)[1])
        assert (LOOPBACK, web_port) in addresses and (LOOPBACK, zmq_port) in addresses
        assert {ip for ip, _ in addresses} <= LOOPBACK_IPS, addresses
        try:  # cross-check the /proc reading where psutil is installed (with IPython)
            import psutil
        except ModuleNotFoundError:
            return
        seen = {(c.laddr.ip, c.laddr.port) for c in
                psutil.Process(server.process.pid).net_connections("inet")
                if c.status == psutil.CONN_LISTEN}
        assert seen == addresses
    assert server.process.poll() is not None  # closed with the context


def test_taken_port_gives_one_clear_error():
    with socket.socket() as busy:
        busy.bind((LOOPBACK, 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(ViewerUnavailable, match=rf"cannot serve on 127\.0\.0\.1:{port}: "
                                                   r"Address already in use"):
            start_server(port=port)


def test_out_of_range_port_is_refused():
    with pytest.raises(ViewerUnavailable, match="port=70000"):
        start_server(port=70000)


def test_visualizer_talks_to_the_server():
    from armlaws.viz.viewer import import_meshcat

    mg = import_meshcat().geometry
    with start_server() as server:
        vis = server.visualizer()
        vis["box"].set_object(mg.Box([0.1, 0.1, 0.1]))
        assert "<title>MeshCat</title>" in vis.static_html()  # the server's own export
