"""``hrc hub`` against LCM's Java hub (``lcm.lcm.TCPService``), both in the same run, ratio
printed (Java / ours: above 1 means ours is faster or quicker).

1. Latency at 30 Hz: one publisher sends ``hrc.skeleton_t`` frames (18 joints, as the
   camera does) at 30 Hz on HRC_SKELETON to three subscriber processes (as the recognizer,
   the robot and a logger listen); each stamps the arrival against the frame's ``utime``
   (CLOCK_REALTIME, one host). Median and 99th percentile over every delivery.
2. Messages/s: the publisher sends the same frames as fast as liblcm will, to the three
   subscribers; deliveries per second of wall time until the last subscriber has them all.
3. Large messages: 1 MB messages as fast as liblcm will, to one subscriber; MB/s.

All clients are liblcm (PyPI ``lcm``) on ``tcpq://127.0.0.1:PORT``, as the cell's are.

    PYTHONPATH=build/dev/stage .venv/bin/python bench/bench_hub.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import json
import math
import select
import signal
import socket
import subprocess
import sys
import time

import lcm
import numpy as np
from hrc_cpp.msg import skeleton_t

LCM_JAR = "/usr/share/java/lcm.jar"
SUBSCRIBERS = 3


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(kind: str) -> tuple[subprocess.Popen, int]:
    port = free_port()
    if kind == "java":
        cmd = ["java", "-cp", LCM_JAR, "lcm.lcm.TCPService", str(port)]
        hub = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        end = time.monotonic() + 10
        while time.monotonic() < end:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                    return hub, port
            except OSError:
                time.sleep(0.05)
        hub.kill()
        raise RuntimeError("the Java hub did not listen")
    cmd = [sys.executable, "-m", "hrc_cpp.runs.hub", "--port", str(port)]
    hub = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    if not select.select([hub.stdout], [], [], 20)[0] or "listening" not in hub.stdout.readline():
        hub.kill()
        raise RuntimeError("hrc hub did not listen")
    hub.stdout.close()
    return hub, port


RECEIVER = r"""
import json, os, sys, time, lcm
from hrc_cpp.msg import skeleton_t
url, channel, want = sys.argv[1], sys.argv[2], int(sys.argv[3])
hello = f"HELLO_{os.getpid()}"
lc = lcm.LCM(url)
lat, n, first, last = [], 0, None, None
def on(ch, data):
    global n, first, last
    now = time.time_ns() // 1000
    if ch == hello:
        print("ready", flush=True)
        return
    if channel == "HRC_SKELETON":
        lat.append(now - skeleton_t.decode(data).utime)
    n += 1
    first = first if first is not None else now
    last = now
lc.subscribe(channel, on)
lc.subscribe(hello, on)
lc.publish(hello, b"")  # comes back once the hub has our subscriptions
while n < want and lc.handle_timeout(10000) > 0:
    pass
print(json.dumps({"n": n, "first": first, "last": last, "lat": lat}), flush=True)
"""


def receivers(url: str, channel: str, want: int, count: int) -> list[subprocess.Popen]:
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", RECEIVER, url, channel, str(want)],
            stdout=subprocess.PIPE,
            text=True,
        )
        for _ in range(count)
    ]
    for p in procs:
        if not select.select([p.stdout], [], [], 30)[0] or p.stdout.readline() != "ready\n":
            raise RuntimeError("a subscriber did not start")
    return procs


def results(procs: list[subprocess.Popen]) -> list[dict]:
    out = []
    for p in procs:
        out.append(json.loads(p.stdout.read()))
        p.wait(timeout=60)
    return out


def skeleton(rng: np.random.Generator, frame: int) -> skeleton_t:
    m = skeleton_t()
    m.frame, m.person_id, m.num_joints = frame, 0, 18
    m.position = rng.uniform(-0.5, 1.5, (18, 3)).tolist()
    m.confidence = rng.uniform(0.5, 1.0, 18).tolist()
    return m


def latency_30hz(url: str, seconds: float) -> tuple[float, float, int]:
    """Median and p99 latency [ms] of 30 Hz skeletons to SUBSCRIBERS processes."""
    n = int(seconds * 30)
    subs = receivers(url, "HRC_SKELETON", n, SUBSCRIBERS)
    lc, rng = lcm.LCM(url), np.random.default_rng(30)
    frames = [skeleton(rng, i) for i in range(n)]
    t0 = time.perf_counter()
    for i, m in enumerate(frames):
        time.sleep(max(0.0, t0 + i / 30 - time.perf_counter()))
        m.utime = time.time_ns() // 1000
        lc.publish("HRC_SKELETON", m.encode())
    lat = np.concatenate([np.asarray(r["lat"], float) for r in results(subs)]) / 1e3
    return float(np.median(lat)), float(np.percentile(lat, 99)), lat.size


def throughput(url: str, channel: str, payloads: list[bytes], count: int) -> float:
    """Deliveries per second, from the first publish to the last delivery."""
    subs = receivers(url, channel, len(payloads), count)
    lc = lcm.LCM(url)
    t0 = time.time_ns() // 1000
    for p in payloads:
        lc.publish(channel, p)
    got = results(subs)
    if any(r["n"] != len(payloads) for r in got):
        raise RuntimeError(f"lost messages: {[r['n'] for r in got]} of {len(payloads)}")
    return sum(r["n"] for r in got) / ((max(r["last"] for r in got) - t0) / 1e6)


def run(kind: str, seconds: float, n_fast: int, n_big: int) -> dict:
    hub, port = start(kind)
    url = f"tcpq://127.0.0.1:{port}"
    try:
        med, p99, deliveries = latency_30hz(url, seconds)
        rng = np.random.default_rng(31)
        frames = [skeleton(rng, i).encode() for i in range(n_fast)]
        rate = throughput(url, "FAST", frames, SUBSCRIBERS)
        big = [rng.bytes(1 << 20) for _ in range(n_big)]
        mbps = throughput(url, "BIG", big, 1)  # messages of 1 MiB: MiB/s
    finally:
        hub.send_signal(signal.SIGINT if kind == "hrc" else signal.SIGTERM)
        hub.wait(timeout=10)
    return {"median": med, "p99": p99, "n": deliveries, "rate": rate, "mbps": mbps}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="of 30 Hz skeletons per hub")
    ap.add_argument("--fast", type=int, default=5000, help="skeletons sent flat out")
    ap.add_argument("--big", type=int, default=50, help="1 MiB messages sent flat out")
    ap.add_argument("--rounds", type=int, default=3, help="of both hubs, order alternating")
    args = ap.parse_args()
    size = len(skeleton(np.random.default_rng(0), 0).encode())
    print(
        f"skeleton_t message: {size} bytes; {SUBSCRIBERS} subscriber processes; medians of "
        f"{args.rounds} rounds, the hubs' order alternating (a shared machine is noisy)"
    )
    runs: dict[str, list[dict]] = {"java": [], "hrc": []}
    for r in range(args.rounds):
        for kind in ("java", "hrc") if r % 2 == 0 else ("hrc", "java"):
            runs[kind].append(run(kind, args.seconds, args.fast, args.big))
    j, h = (
        {k: float(np.median([x[k] for x in runs[kind]])) for k in runs[kind][0]}
        for kind in ("java", "hrc")
    )
    rows = [
        ("30 Hz skeleton latency, median [ms]", "median", j["median"] / h["median"]),
        ("30 Hz skeleton latency, p99 [ms]", "p99", j["p99"] / h["p99"]),
        ("skeletons flat out [deliveries/s]", "rate", h["rate"] / j["rate"]),
        ("1 MiB messages flat out [MiB/s]", "mbps", h["mbps"] / j["mbps"]),
    ]
    print(f"{'':40s} {'Java TCPService':>16s} {'hrc hub':>12s} {'ratio':>8s}")
    for name, key, ratio in rows:
        print(f"{name:40s} {j[key]:16.2f} {h[key]:12.2f} {ratio:7.2f}x")
    print(f"latency over {h['n']:.0f} deliveries per hub and round; ratio above 1: ours faster")
    if not all(math.isfinite(r) for _, _, r in rows):
        sys.exit(1)


if __name__ == "__main__":
    main()
