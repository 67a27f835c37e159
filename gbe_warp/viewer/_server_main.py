"""meshcat's ZMQ/web server, bound to 127.0.0.1 only. Run by file path (not `-m`), so the
server process imports meshcat alone, never gbe_warp or Warp.

meshcat 0.3.2's `ZMQWebSocketBridge` binds its ZMQ socket to the host it is given but starts
its web server with `app.listen(port)`, which listens on every interface; here `listen` is
pinned to the loopback address."""

import sys

from meshcat.servers.zmqserver import ZMQWebSocketBridge

HOST = "127.0.0.1"


class LoopbackBridge(ZMQWebSocketBridge):
    def make_app(self):
        app = super().make_app()
        listen = app.listen

        def listen_on_loopback(port, **kwargs):
            kwargs["address"] = HOST
            return listen(port, **kwargs)

        app.listen = listen_on_loopback
        return app


def main() -> None:
    bridge = LoopbackBridge(host=HOST)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    sys.exit(main())
