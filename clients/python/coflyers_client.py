"""A small client for the coflyers commander's control socket (protocol version 1).

Standard library only. Drives a running ``coflyers fly`` from a script::

    from coflyers_client import Commander

    with Commander("/run/user/1000/coflyers/lab.sock") as cf:
        cf.takeoff()                        # every drone, to the commander's takeoff height
        cf.wait_for_mode("hover", timeout_s=20)
        cf.algorithm([0, 1, 2])             # hand drones 0-2 to the swarm plugin
        cf.set_params({"v_flock": 0.3})
        cf.swap("vicsek1995", {"v_flock": 0.2})
        cf.land()
        cf.wait_for_mode("idle", timeout_s=30)

The protocol is documented in core/commander/docs/control-protocol.md. Errors the commander
reports raise :class:`CommanderError`; a commander speaking another protocol version raises
:class:`ProtocolError`.
"""

import json
import socket
import time

PROTOCOL_VERSION = 1
MAX_LINE_BYTES = 1 << 20

__all__ = ["Commander", "CommanderError", "ProtocolError", "PROTOCOL_VERSION"]


class CommanderError(RuntimeError):
    """The commander refused a request (its message names why)."""


class ProtocolError(RuntimeError):
    """The reply was not valid protocol (or the version is not one this client speaks)."""


def _drones(drones):
    if drones is None or drones == "all":
        return "all"
    return {"ids": [int(d) for d in drones]}


def _params(params):
    items = params.items() if isinstance(params, dict) else params
    return [[str(k), float(v)] for k, v in items]


class Commander:
    """One connection to a commander's control socket."""

    def __init__(self, path, timeout_s=30.0, check_version=True):
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._sock.settimeout(timeout_s)
        self._sock.connect(str(path))
        self._buf = b""
        if check_version:
            version = self.status().get("protocol_version", 0)
            if version != PROTOCOL_VERSION:
                self.close()
                raise ProtocolError(
                    f"{path}: the commander speaks control protocol {version}; "
                    f"this client speaks {PROTOCOL_VERSION}"
                )

    def close(self):
        self._sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def request(self, obj):
        """Sends one request object and returns its ``result`` (raises on ``ok: false``)."""
        self._sock.sendall(json.dumps(obj).encode() + b"\n")
        while b"\n" not in self._buf:
            if len(self._buf) > MAX_LINE_BYTES:
                raise ProtocolError("reply line longer than the protocol allows")
            chunk = self._sock.recv(65536)
            if not chunk:
                raise ProtocolError("the commander closed the connection")
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        try:
            reply = json.loads(line)
        except ValueError as e:
            raise ProtocolError(f"reply is not JSON: {e}") from None
        if not isinstance(reply, dict) or "ok" not in reply:
            raise ProtocolError(f"reply without `ok`: {line[:200]!r}")
        if not reply["ok"]:
            raise CommanderError(reply.get("error", "unknown error"))
        return reply.get("result")

    def status(self):
        """The commander's status (a dict; see the protocol document)."""
        return self.request({"op": "status"})

    def flight(self, command, drones=None):
        """``takeoff``, ``algorithm``, ``hover``, ``land`` or ``emergency`` for ``drones``
        (None or "all", or a list of ids)."""
        return self.request({"op": "flight", "command": command, "drones": _drones(drones)})

    def takeoff(self, drones=None):
        return self.flight("takeoff", drones)

    def algorithm(self, drones=None):
        return self.flight("algorithm", drones)

    def hover(self, drones=None):
        return self.flight("hover", drones)

    def land(self, drones=None):
        return self.flight("land", drones)

    def emergency(self, drones=None):
        return self.flight("emergency", drones)

    def set_params(self, params):
        """Sets parameters of the running plugin (a dict or (name, value) pairs)."""
        return self.request({"op": "set_params", "params": _params(params)})

    def swap(self, plugin, params=None, handover=False):
        """Swaps in ``plugin`` (a built-in name or a .so path); returns its generation."""
        return self.request(
            {
                "op": "swap",
                "plugin": str(plugin),
                "params": _params(params or {}),
                "handover": bool(handover),
            }
        )

    def shutdown(self):
        return self.request({"op": "shutdown"})

    def modes(self):
        """{drone id: mode name}."""
        return {d["id"]: d["mode"] for d in self.status()["drones"]}

    def wait_for_mode(self, mode, drones=None, timeout_s=30.0, poll_s=0.05):
        """Polls until every selected drone is in ``mode`` (a name or a set of names); returns
        the status. Raises TimeoutError naming the drones that are not."""
        wanted = {mode} if isinstance(mode, str) else set(mode)
        ids = None if drones is None or drones == "all" else {int(d) for d in drones}
        end = time.monotonic() + timeout_s
        while True:
            s = self.status()
            rows = [d for d in s["drones"] if ids is None or d["id"] in ids]
            behind = [f'{d["id"]} ({d["mode"]})' for d in rows if d["mode"] not in wanted]
            if not behind:
                return s
            if time.monotonic() > end:
                raise TimeoutError(f"not {'/'.join(sorted(wanted))}: {', '.join(behind)}")
            time.sleep(poll_s)


if __name__ == "__main__":
    import argparse

    p = argparse.ArgumentParser(description="coflyers commander control client")
    p.add_argument("socket")
    p.add_argument("op", choices=["status", "takeoff", "algorithm", "hover", "land",
                                  "emergency", "shutdown"])
    p.add_argument("--drones", type=lambda s: [int(x) for x in s.split(",")], default=None)
    a = p.parse_args()
    with Commander(a.socket) as cf:
        if a.op == "status":
            print(json.dumps(cf.status(), indent=2))
        elif a.op == "shutdown":
            cf.shutdown()
        else:
            cf.flight(a.op, a.drones)
