"""A meshcat server bound to 127.0.0.1 only that exits when its parent process is gone.

Run as `python -m robot_containment.viz.server --parent PID`; it prints `zmq_url=...` and
`web_url=...` and then stays silent (meshcat's own logging goes to /dev/null, so that no unread
pipe ever fills; see shared/notes/meshcat.md).
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time


def _watch_parent(parent: int, period: float = 0.5) -> None:
    while True:
        time.sleep(period)
        try:
            os.kill(parent, 0)
        except OSError:
            os._exit(0)
        if os.getppid() != parent:
            os._exit(0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--parent", type=int, required=True, help="exit when this process id is gone")
    args = parser.parse_args()
    import tornado.web

    listen = tornado.web.Application.listen

    def loopback_listen(self, port, address="127.0.0.1", **kwargs):
        return listen(self, port, address="127.0.0.1", **kwargs)

    tornado.web.Application.listen = loopback_listen
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    bridge = ZMQWebSocketBridge(host="127.0.0.1")
    print(f"zmq_url={bridge.zmq_url}")
    print(f"web_url={bridge.web_url}", flush=True)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.dup2(devnull, sys.stderr.fileno())
    threading.Thread(target=_watch_parent, args=(args.parent,), daemon=True).start()
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
