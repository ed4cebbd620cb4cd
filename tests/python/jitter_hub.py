"""A test hub that delivers the clock's ticks late, by a seeded random delay per client.

`hrc hub` with one change: a frame on HRC_SIM_CLOCK reaches each client up to
``--max-delay-ms`` later than the rest of the traffic (frames to one client keep their
order). A real hub gives no order between what different publishers send, and a loaded
machine delays one process's tick while another already answers it: this makes that
happen on every tick instead of once in a thousand. Run as
``python jitter_hub.py --port P --max-delay-ms D --seed S``; prints hrc hub's ready line.
"""

from __future__ import annotations

import argparse
import asyncio
import random
import sys

from hrc_cpp.runs import hub

CLOCK = "HRC_SIM_CLOCK"


class JitterHub(hub.Hub):
    def __init__(self, max_delay_s: float, seed: int) -> None:
        super().__init__(log=lambda line: None)
        self._max_delay_s = max_delay_s
        self._rng = random.Random(seed)
        self._due: dict[hub.ClientConnection, float] = {}  # each client's last delayed frame

    def relay(self, channel: str, frame: bytes | bytearray) -> None:
        if channel != CLOCK:
            return super().relay(channel, frame)
        loop = asyncio.get_running_loop()
        for c in tuple(self.clients):
            if not (c.open and c.wants(channel)):
                continue
            due = max(self._due.get(c, 0.0), loop.time() + self._rng.uniform(0, self._max_delay_s))
            self._due[c] = due
            loop.call_at(due, lambda c=c: c.open and c.send(frame))


async def serve(port: int, max_delay_s: float, seed: int) -> None:
    loop = asyncio.get_running_loop()
    h = JitterHub(max_delay_s, seed)
    server = await loop.create_server(lambda: hub.ClientConnection(h), "127.0.0.1", port)
    print(f"hrc hub: listening on 127.0.0.1:{port}", flush=True)
    async with server:
        await server.serve_forever()


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--port", type=int, required=True)
    p.add_argument("--max-delay-ms", type=float, default=3.0)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    asyncio.run(serve(a.port, 1e-3 * a.max_delay_ms, a.seed))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
