#!/usr/bin/python3
"""The Python binding (client/python/facecast) against a real facecast-server process, with
tokens from the real facecast-token: publish and receive with numpy and with plain lists, the
roster and events, callbacks, the error paths, and the record_csv.py example end to end.

Run by CTest (tests/capi/CMakeLists.txt) with FACECAST_BIN_DIR (build/bin), FACECAST_LIBRARY
(the built libfacecast.so.1) and PYTHONPATH (client/python) set.
"""
import csv
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import facecast

BIN = os.environ.get("FACECAST_BIN_DIR", "build/bin")
EXAMPLES = os.path.join(os.path.dirname(os.path.abspath(facecast.__file__)), "..", "examples")
WIRE_STEP = 1.0 / 1023.0  # weights travel as 10-bit values


def pattern(c):
    return (c + 1) / 29.0


def wait_for(pred, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.005)
    return pred()


class Server:
    """facecast-server on 127.0.0.1 (the kernel picks the port; read from its first log line)."""

    def __init__(self):
        self.dir = tempfile.mkdtemp(prefix="facecast_py_")
        self.key = os.path.join(self.dir, "host.key")
        subprocess.run([f"{BIN}/facecast-token", "--generate-key", self.key], check=True,
                       capture_output=True)
        self.log = open(os.path.join(self.dir, "server.log"), "w+")
        self.proc = subprocess.Popen([f"{BIN}/facecast-server", "--listen", "127.0.0.1:0",
                                      "--key", self.key], stdout=self.log, stderr=subprocess.STDOUT)
        self.port = None

        def port():
            with open(self.log.name) as f:
                m = re.search(r"\(port (\d+)\)", f.read())
            self.port = int(m.group(1)) if m else None
            return self.port is not None
        if not wait_for(port, 10):
            raise RuntimeError(f"facecast-server did not start; log: {self.log.name}")

    def token(self, session, participant, role="publish"):
        path = os.path.join(self.dir, f"{session}_{participant}.token")
        subprocess.run([f"{BIN}/facecast-token", "--key", self.key, "--server",
                        f"127.0.0.1:{self.port}", "--session", session, "--participant",
                        str(participant), "--role", role, "--out", path], check=True,
                       capture_output=True)
        return path

    def stop(self):
        self.proc.terminate()
        self.proc.wait(10)
        self.log.close()
        shutil.rmtree(self.dir, ignore_errors=True)


class Publisher(threading.Thread):
    """Publishes the pattern (weights[c] = (c + 1) / 29) every 5 ms until stopped."""

    def __init__(self, client):
        super().__init__(daemon=True)
        self.client, self.running, self.sent = client, True, 0

    def run(self):
        weights = [pattern(c) for c in range(len(facecast.CHANNELS))]
        while self.running:
            if self.client.publish(weights, position=(0.0, 1.5, 0.0), confidence=0.75,
                                   flags=facecast.FLAG_SIMULATED):
                self.sent += 1
            time.sleep(0.005)

    def stop(self):
        self.running = False
        self.join()


class PythonBinding(unittest.TestCase):
    def setUp(self):
        self.server = Server()
        self.clients = []

    def tearDown(self):
        for c in self.clients:
            c.close()
        self.server.stop()

    def connect(self, *args, **kwargs):
        c = facecast.Client(*args, **kwargs)
        self.clients.append(c)
        return c

    def session(self, **viewer_options):
        alice = self.connect(self.server.token("room", 1))
        viewer = self.connect(self.server.token("room", 9, "subscribe"), **viewer_options)
        self.assertTrue(alice.wait_connected(10) and viewer.wait_connected(10))
        self.assertTrue(wait_for(lambda: len(viewer.roster()) == 1, 5))
        return alice, viewer

    def receive(self, viewer, alice, n=20):
        """Samples alice (id 1) until n frames were shown; returns the last."""
        pub = Publisher(alice)
        pub.start()
        frames = []
        try:
            self.assertTrue(wait_for(lambda: (f := viewer.sample(1)) is not None and
                                     frames.append(f) is None and len(frames) >= n, 8))
        finally:
            pub.stop()
        return frames[-1], pub.sent

    def check_pattern(self, frame):
        self.assertEqual(frame.participant_id, 1)
        for c in range(1, len(facecast.CHANNELS)):
            self.assertAlmostEqual(float(frame.weights[c]), pattern(c), delta=WIRE_STEP)
        self.assertAlmostEqual(frame.position[1], 1.5, delta=0.002)
        self.assertAlmostEqual(frame.confidence, 0.75, delta=1 / 255)
        self.assertEqual(frame.flags, facecast.FLAG_SIMULATED)
        self.assertIn(frame.state, facecast.SAMPLE_STATES)

    def test_module(self):
        self.assertEqual(facecast.version()[0], 1)
        self.assertEqual(facecast.schema(), (1, 1, 28))
        self.assertEqual(len(facecast.CHANNELS), 28)
        self.assertEqual(facecast.CHANNELS[8], "jawOpen")
        self.assertEqual(facecast.CHANNEL_INDEX["mouthRollUpper"], 27)
        self.assertTrue(facecast.HAVE_NUMPY)  # python3-numpy is a listed dependency
        t = facecast.now_us()
        time.sleep(0.02)
        self.assertGreaterEqual(facecast.now_us() - t, 19000)

    def test_publish_receive_with_numpy(self):
        import numpy as np
        alice, viewer = self.session()
        self.assertEqual([(m.participant_id, m.role) for m in viewer.roster()], [(1, "publish")])
        self.assertIsNone(viewer.sample(1))  # in the roster, sent nothing yet
        frame, sent = self.receive(viewer, alice)
        self.assertIsInstance(frame.weights, np.ndarray)
        self.assertEqual(frame.weights.dtype, np.float32)
        self.assertEqual(frame.weights.shape, (28,))
        self.check_pattern(frame)
        self.assertAlmostEqual(frame.weight("jawOpen"), pattern(8), delta=WIRE_STEP)
        self.assertEqual(set(frame.as_dict()), set(facecast.CHANNELS))
        # A numpy array and a dict publish too.
        self.assertTrue(alice.publish(np.full(28, 0.25, np.float32)))
        self.assertTrue(alice.publish({"jawOpen": 0.5, "cheekPuff": 1.0}))
        sa, sv = alice.stats(), viewer.stats()
        self.assertEqual(sa["state"], "connected")
        self.assertEqual(sa["role"], "publish")
        self.assertEqual(sa["frames_sent"], sent + 2)
        self.assertGreater(sv["frames_received"], 0)
        ms = viewer.member_stats(1)
        self.assertGreater(ms["frames_received"], 0)
        self.assertIsNone(viewer.member_stats(55))
        kinds = [(e.kind, e.participant_id) for e in viewer.events()]
        self.assertEqual(kinds[:2], [("connected", 9), ("joined", 1)])
        alice.close()
        self.assertTrue(wait_for(lambda: viewer.roster() == [], 5))
        self.assertIn(("left", 1), [(e.kind, e.participant_id) for e in viewer.events()])

    def test_plain_lists_without_numpy(self):
        alice, viewer = self.session(use_numpy=False)
        frame, _ = self.receive(viewer, alice)
        self.assertIsInstance(frame.weights, list)
        self.check_pattern(frame)

    def test_package_works_when_numpy_is_absent(self):
        # A fresh interpreter in which `import numpy` fails, as on a machine without it.
        alice = self.connect(self.server.token("room", 1))
        self.assertTrue(alice.wait_connected(10))
        code = f"""
import sys, time
sys.modules["numpy"] = None
import facecast
assert not facecast.HAVE_NUMPY
c = facecast.Client({self.server.token("room", 9, "subscribe")!r})
assert c.wait_connected(10)
end = time.monotonic() + 8
while time.monotonic() < end and (f := c.sample(1)) is None:
    time.sleep(0.01)
print(type(f.weights).__name__, round(f.weights[5], 3))
"""
        pub = Publisher(alice)
        pub.start()
        try:
            out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                 timeout=30)
        finally:
            pub.stop()
        self.assertEqual(out.returncode, 0, out.stderr)
        self.assertEqual(out.stdout.split(), ["list", str(round(pattern(5), 3))])

    def test_callbacks(self):
        alice, viewer = self.session()
        frames, events = [], []
        viewer.on_frame(frames.append)
        viewer.on_event(events.append)
        pub = Publisher(alice)
        pub.start()
        try:
            calls = 0

            def enough():
                nonlocal calls
                calls += viewer.dispatch()
                return len(frames) >= 10
            self.assertTrue(wait_for(enough, 8))
        finally:
            pub.stop()
        self.assertEqual(calls, len(frames) + len(events))
        self.assertEqual(events[0].kind, "connected")
        self.check_pattern(frames[-1])
        viewer.on_frame(None)
        n = len(frames)
        viewer.dispatch()
        self.assertEqual(len(frames), n)

    def test_errors_say_what_is_wrong(self):
        with self.assertRaises(facecast.FacecastError) as e:
            facecast.Client("/nonexistent/me.token")
        self.assertEqual(e.exception.status, facecast.ERR_TOKEN)
        self.assertEqual(e.exception.name, "FACECAST_ERR_TOKEN")
        self.assertIn("/nonexistent/me.token", str(e.exception))
        with self.assertRaises(facecast.FacecastError) as e:
            facecast.Client(b"\x00" * 10)
        self.assertIn("448", str(e.exception))
        with self.assertRaises(facecast.FacecastError) as e:
            facecast.Client(self.server.token("room", 2), min_delay_ms=900)
        self.assertEqual(e.exception.status, facecast.ERR_INVALID_ARGUMENT)
        alice, viewer = self.session()
        with self.assertRaises(facecast.FacecastError) as e:
            viewer.publish([0.0] * 28)
        self.assertEqual(e.exception.status, facecast.ERR_ROLE)
        self.assertIn("subscribe", str(e.exception))
        with self.assertRaises(ValueError):
            alice.publish([0.0] * 5)
        with self.assertRaises(KeyError):
            alice.publish({"eyeBlinkLeft": 1.0})
        with self.assertRaises(facecast.FacecastError) as e:
            alice.publish([float("nan")] * 28)
        self.assertEqual(e.exception.status, facecast.ERR_INVALID_ARGUMENT)
        viewer.close()
        with self.assertRaises(facecast.FacecastError):
            viewer.stats()
        # A library that is not there: the import says where it looked and what to set.
        out = subprocess.run([sys.executable, "-c", "import facecast"], capture_output=True,
                             text=True, env=dict(os.environ, FACECAST_LIBRARY="/nonexistent/x.so"))
        self.assertNotEqual(out.returncode, 0)
        self.assertIn("/nonexistent/x.so", out.stderr)
        self.assertIn("FACECAST_LIBRARY", out.stderr)

    def test_notebook_example(self):
        # Run as a script, with a watcher in the session that must see the published smile.
        watcher = self.connect(self.server.token("room", 9, "subscribe"))
        self.assertTrue(watcher.wait_connected(10))
        run = subprocess.Popen([sys.executable, os.path.join(EXAMPLES, "notebook.py")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=dict(os.environ, FACECAST_TOKEN=self.server.token("room", 1)))
        smiles = []
        end = time.monotonic() + 20
        while run.poll() is None and time.monotonic() < end:
            f = watcher.sample(1)
            if f is not None and f.state == "interpolated":
                smiles.append(f.weight("mouthSmileLeft"))
            time.sleep(0.01)
        out, err = run.communicate(timeout=30)
        self.assertEqual(run.returncode, 0, err)
        self.assertIn("connected: True", out)
        self.assertIn("1 members; (0, 28) weights", out)  # the watcher, who sends nothing
        # The 0.5 Hz smile swept most of [0, 1] while the watcher looked.
        self.assertGreater(len(smiles), 50)
        self.assertLess(min(smiles), 0.2)
        self.assertGreater(max(smiles), 0.8)

    def test_record_csv_example(self):
        alice = self.connect(self.server.token("room", 1))
        self.assertTrue(alice.wait_connected(10))
        out_csv = os.path.join(self.server.dir, "session.csv")
        pub = Publisher(alice)
        pub.start()
        try:
            run = subprocess.run([sys.executable, os.path.join(EXAMPLES, "record_csv.py"),
                                  "--token", self.server.token("room", 9, "subscribe"),
                                  "--out", out_csv, "--seconds", "2.5", "--rate", "50"],
                                 capture_output=True, text=True, timeout=60)
        finally:
            pub.stop()
        self.assertEqual(run.returncode, 0, run.stderr)
        self.assertIn("record_csv: wrote", run.stderr)
        with open(out_csv, newline="") as f:
            rows = list(csv.DictReader(f))
        self.assertGreater(len(rows), 40)  # 50 Hz for ~2 s once connected
        for r in rows:
            self.assertEqual(r["participant"], "1")
            self.assertAlmostEqual(float(r["mouthSmileLeft"]), pattern(14), delta=WIRE_STEP + 1e-4)
            self.assertAlmostEqual(float(r["head_y"]), 1.5, delta=0.002)
        bad = subprocess.run([sys.executable, os.path.join(EXAMPLES, "record_csv.py"), "--token",
                              "/nonexistent.token", "--out", out_csv], capture_output=True,
                             text=True, timeout=60)
        self.assertEqual(bad.returncode, 1)
        self.assertIn("/nonexistent.token", bad.stderr)


if __name__ == "__main__":
    unittest.main(verbosity=2)
