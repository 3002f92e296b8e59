"""The embedded MQTT broker (amqtt), used when no --broker is given.

It runs in its own process (``python -m cbtools.twin.broker --port P``) so that its event
loop never competes with the control loop for the GIL, and it sets TCP_NODELAY on every
accepted socket (asyncio does too; this makes it explicit and independent of the version).
"""
from __future__ import annotations

import argparse
import asyncio
import logging
import os
import subprocess
import sys
import time
from contextlib import contextmanager

from cbtools.twin.transport import Address, TransportError, check_reachable, free_port, set_nodelay


def _broker_class():
    from amqtt.broker import Broker

    class NoDelayBroker(Broker):
        async def stream_connected(self, reader, writer, listener_name):
            set_nodelay(writer.get_extra_info("socket"))
            await super().stream_connected(reader, writer, listener_name)

    return NoDelayBroker


async def _serve(host: str, port: int) -> None:
    config = {"listeners": {"default": {"type": "tcp", "bind": f"{host}:{port}"}},
              "plugins": {"amqtt.plugins.authentication.AnonymousAuthPlugin": {"allow_anonymous": True}}}
    broker = _broker_class()(config)
    await broker.start()
    print("ready", flush=True)
    await asyncio.Event().wait()


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description="embedded MQTT broker for cbtools twin")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, required=True)
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    for name in ("amqtt", "transitions"):
        logging.getLogger(name).setLevel(logging.CRITICAL)
    try:
        asyncio.run(_serve(a.host, a.port))
    except KeyboardInterrupt:
        pass


@contextmanager
def embedded_broker(host: str = "127.0.0.1", port: int | None = None, timeout_s: float = 20.0):
    """Start the broker in a child process; yields its Address; stops it on exit."""
    port = port or free_port(host)
    proc = subprocess.Popen([sys.executable, "-m", "cbtools.twin.broker", "--host", host, "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        t_end = time.monotonic() + timeout_s
        line = proc.stdout.readline()
        if line.strip() != "ready":
            raise TransportError(f"the embedded MQTT broker on {host}:{port} did not start")
        addr = Address(host, port)
        while True:
            try:
                check_reachable(addr, "embedded MQTT broker", 0.5)
                break
            except TransportError:
                if time.monotonic() > t_end:
                    raise
                time.sleep(0.05)
        yield addr
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


if __name__ == "__main__":
    main()
