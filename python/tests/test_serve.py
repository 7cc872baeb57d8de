"""regolith serve: replies equal the Simulator's frames (which equal the CLI's files), eight
concurrent clients get what one client gets, 1,000 malformed requests all get a 4xx with a
JSON error and leave the server alive with flat memory, and clients that go away mid-reply
or before it cost nothing but their own reply."""
import json
import random
import socket
import struct
import subprocess
import threading
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import regolith
from regolith import Client, ServerError

SETS = ["camera.width=40", "camera.height=32", "render.spp=2", "render.max_bounces=1", "truth.landmarks=20"]
SUN = [1.4e8, 3e7, 0.0]
POSES = [dict(cam_km=[3.5 * np.cos(a), 3.5 * np.sin(a), 0.5], sun_km=SUN, frame=k)
         for k, a in enumerate(np.linspace(0, 2, 5))]


def start(regolith_bin, sets):
    args = [str(regolith_bin), "serve", "--listen", "127.0.0.1:0", "--threads", "2", "--queue", "64"]
    args += [a for s in sets for a in ("--set", s)]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    assert "serving on http://" in line, proc.stderr.read()
    return proc, line.split("serving on ")[1].strip()


@pytest.fixture(scope="module")
def server(regolith_bin):
    proc, url = start(regolith_bin, SETS)
    yield proc, url
    proc.kill()
    proc.wait()


def rss_kib(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError("no VmRSS")


def test_health_scenario_and_replies_equal_the_simulator(server):
    _, url = server
    c = Client(url)
    assert c.health()["status"] == "ok"
    info = c.scenario()
    assert (info["width"], info["height"]) == (40, 32) and "image" in info["outputs"]
    sim = regolith.Simulator(set=SETS, threads=2)
    outputs = ["image", "radiance", "depth", "normals", "mask", "shadow", "limbs", "features"]
    for pose in POSES[:2]:
        got = c.render(**pose, outputs=outputs)
        want = sim.render(**pose)
        for name in ["image", "radiance", "depth", "normals", "mask", "shadow"]:
            a, b = got[name], getattr(want, name)
            assert a.dtype == b.dtype and a.shape == b.shape, name
            assert np.array_equal(a.view(np.uint8), b.view(np.uint8)), name  # NaN bit for bit
        assert got["limbs"] == want.limbs and got["features"] == want.features
        assert got["meta"]["frame"] == want.meta
        assert got["meta"]["exposure"] == sim.exposure


def test_eight_concurrent_clients_get_the_single_client_replies(server):
    _, url = server
    c = Client(url)
    single = [c.render(**p, outputs=["image", "depth"]) for p in POSES]
    errors, mismatches = [], []

    def client(seed):
        rng = random.Random(seed)
        mine = Client(url)
        for _ in range(100):
            k = rng.randrange(len(POSES))
            try:
                r = mine.render(**POSES[k], outputs=["image", "depth"])
            except Exception as e:  # noqa: BLE001 - counted
                errors.append(repr(e))
                continue
            same = np.array_equal(r["image"], single[k]["image"]) and \
                np.array_equal(r["depth"].view(np.uint32), single[k]["depth"].view(np.uint32))
            if not same:
                mismatches.append(k)

    threads = [threading.Thread(target=client, args=(s,)) for s in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == [] and mismatches == []


def raw_post(url, body, path="/render", method="POST", headers=None):
    req = urllib.request.Request(url + path, data=body, method=method, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


def fuzz_bodies(rng):
    """Malformed or out-of-range requests of every kind (each must be refused)."""
    good = {"cam_km": [3.5, 0, 0], "sun_km": SUN}
    def with_(**kw):
        d = dict(good)
        d.update(kw)
        return json.dumps(d).encode()
    kinds = [
        lambda: bytes(rng.randrange(256) for _ in range(rng.randrange(1, 200))),   # garbage
        lambda: b'{"cam_km": [NaN, 0, 0], "sun_km": [1e8, 0, 0]}',                 # NaN literal
        lambda: b'{"cam_km": [Infinity, 0, 0], "sun_km": [1e8, 0, 0]}',
        lambda: json.dumps(good).encode()[: rng.randrange(1, 30)],                 # cut short
        lambda: with_(**{rng.choice(["fov", "width", "spp", "x"]): rng.random()}),  # unknown field
        lambda: with_(cam_km=[rng.uniform(-0.05, 0.05) for _ in range(3)]),          # inside the body
        lambda: with_(cam_km=[1e200, 1e200, 1e200]),                               # huge
        lambda: with_(cam_km=[1e-200, 0, 0]),
        lambda: with_(sun_km=[10.0, 0, 0]),                                        # Sun too close
        lambda: with_(cam_km=[1, 2]),                                              # wrong length
        lambda: with_(cam_km="far"),                                               # wrong type
        lambda: with_(q_cam=[rng.random() * 3, 0, 0, 0.1]),                        # not unit
        lambda: with_(exposure_s=-rng.random()),
        lambda: with_(frame=-1),
        lambda: with_(frame=2 ** 70),
        lambda: with_(time="not a time"),
        lambda: with_(outputs=["image", "everything"]),
        lambda: with_(outputs="image"),
        lambda: with_(outputs=["flow"]),
        lambda: b"[1, 2, 3]",
        lambda: b"",
        lambda: b"{" * 5000,                                                       # deep nesting
        lambda: b'{"cam_km": [' + b"1," * 30000 + b'1], "sun_km": [1e8, 0, 0]}',  # huge body
    ]
    return [rng.choice(kinds)() for _ in range(1000)]


def test_a_thousand_bad_requests_get_4xx_and_the_server_lives(server):
    proc, url = server
    c = Client(url)
    good = c.render(**POSES[0])
    rss0 = rss_kib(proc.pid)
    rng = random.Random(7)
    statuses, good_replies = [], []

    def good_client():
        for _ in range(20):
            good_replies.append(np.array_equal(Client(url).render(**POSES[0])["image"], good["image"]))

    t = threading.Thread(target=good_client)
    t.start()
    for body in fuzz_bodies(rng):
        status, reply = raw_post(url, body)
        statuses.append(status)
        assert 400 <= status < 500, (status, body[:80], reply[:200])
        assert "error" in json.loads(reply), reply
    t.join()
    assert len(statuses) == 1000 and good_replies == [True] * 20
    for path, method in [("/nowhere", "GET"), ("/render", "GET"), ("/health", "POST")]:
        status, reply = raw_post(url, None if method == "GET" else b"{}", path=path, method=method)
        assert status in (404, 405) and "error" in json.loads(reply)
    with pytest.raises(ServerError) as e:
        c.post({"cam_km": [3.5, 0, 0]})
    assert e.value.status == 400 and "sun_km" in e.value.message
    assert c.health()["status"] == "ok" and proc.poll() is None
    assert rss_kib(proc.pid) - rss0 < 16 * 1024, "memory grew"


def test_clients_gone_mid_reply_or_before_it_cost_only_their_reply(server):
    proc, url = server
    host, port = url.removeprefix("http://").split(":")
    body = json.dumps(dict(POSES[1], outputs=["image", "radiance", "depth", "normals", "mask"])).encode()
    request = (f"POST /render HTTP/1.1\r\nHost: {host}\r\nContent-Length: {len(body)}\r\n\r\n").encode() + body
    for read_first in [0, 100] * 5:
        s = socket.create_connection((host, int(port)))
        s.sendall(request)
        if read_first:
            s.recv(read_first)
        # Reset, not a clean close: the server's next write fails.
        s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        s.close()
    c = Client(url)
    assert c.health()["status"] == "ok" and proc.poll() is None
    assert c.render(**POSES[1])["image"].shape == (32, 40)


def test_a_client_killed_while_the_reply_is_written_costs_only_its_reply(regolith_bin):
    """Replies of ~20 MB (1024 x 1024 radiance, depth, normals), far beyond the socket
    buffers: the client reads 64 KiB and resets, so the server's writes fail mid-reply."""
    proc, url = start(regolith_bin, ["camera.width=1024", "camera.height=1024", "render.quality=preview"])
    try:
        host, port = url.removeprefix("http://").split(":")
        body = json.dumps(dict(POSES[1], outputs=["radiance", "depth", "normals"])).encode()
        head = f"POST /render HTTP/1.1\r\nHost: {host}\r\nContent-Length: {len(body)}\r\n\r\n"
        for _ in range(3):
            s = socket.create_connection((host, int(port)))
            s.sendall(head.encode() + body)
            got = 0
            while got < 64 * 1024:
                got += len(s.recv(65536))
            s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            s.close()
        c = Client(url)
        assert c.health()["status"] == "ok" and proc.poll() is None
        r = c.render(**POSES[1], outputs=["depth", "normals"])
        assert r["normals"].shape == (1024, 1024, 3)
    finally:
        proc.kill()
        proc.wait()


def test_malformed_http_leaves_the_server_serving(server):
    """Broken HTTP, not only broken JSON: a garbage request line, a lying or absurd
    Content-Length, a header block cut short, an endless header, each on its own connection
    and then dropped; the server answers a good request after them."""
    proc, url = server
    host, port = url.removeprefix("http://").split(":")
    heads = [
        b"GARBAGE\r\n\r\n",
        b"POST /render HTTP/1.1\r\nContent-Length: 99999999999999999999\r\n\r\n{}",
        b"POST /render HTTP/1.1\r\nContent-Length: -5\r\n\r\n{}",
        b"POST /render HTTP/1.1\r\nContent-Length: 1000000\r\n\r\n{\"cam_km\": [",
        b"POST /render HTTP/1.1\r\nHost: x\r\n",
        b"GET /health HTTP/1.1\r\nX: " + b"a" * 200000 + b"\r\n\r\n",
        b"\x00\xff\x13\x37" * 64,
    ]
    for head in heads:
        s = socket.create_connection((host, int(port)), timeout=10)
        try:
            s.sendall(head)
            s.shutdown(socket.SHUT_WR)
            s.recv(4096)
        except OSError:
            pass
        finally:
            s.close()
    c = Client(url)
    assert c.health()["status"] == "ok" and proc.poll() is None
    assert c.render(**POSES[0])["image"].shape == (32, 40)
