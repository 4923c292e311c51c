"""hil/qcar_agent.py, the on-car agent, against a fake `pal` that records commands."""
import importlib.util
import json
import math
import os
import socket
import sys

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "tests", "python", "fakepal"))
from pal.products.qcar import QCar, QCarLidar  # noqa: E402  (the fake)

spec = importlib.util.spec_from_file_location("qcar_agent", os.path.join(ROOT, "hil", "qcar_agent.py"))
qa = importlib.util.module_from_spec(spec)
spec.loader.exec_module(qa)


KEY = bytes(range(32))


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def setup(lidar=None):
    clock = Clock()
    QCar.clock = clock
    car = QCar()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    logs = []
    agent = qa.CarAgent(car, sock, KEY, (1.8, 0.0), 90.0, watchdog_s=0.5, lidar=lidar, clock=clock, log=logs.append)
    pc = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    pc.settimeout(1.0)
    return clock, car, agent, sock.getsockname(), pc, logs


def exchange(agent, pc, addr, msg, key=KEY):
    """Sends `msg` sealed with `key` (a command for the car's session unless it names
    one), steps the agent once, returns its reply, checking the reply's seal."""
    if isinstance(msg, dict):
        if msg.get("type") == "command":
            msg = {"car": agent.session, **msg}
        msg = json.dumps(msg).encode()
    pc.sendto(qa.seal(key, msg), addr)
    agent.step()
    reply = qa.unseal(KEY, pc.recv(4096))
    assert reply is not None, "the car's reply is not sealed with its key"
    return json.loads(reply)


def run(clock, agent, seconds):
    for _ in range(int(round(seconds / 0.01))):
        clock.t += 0.01
        agent.step()


def test_it_holds_the_commanded_speed_with_the_papers_controller():
    clock, car, agent, addr, pc, _ = setup()
    seq = 0
    for _ in range(30):  # 3 s, a command every 100 ms (the leaseway agent's period)
        seq += 1
        r = exchange(agent, pc, addr, {"v": 3, "type": "command", "session": 1, "seq": seq, "t_agent": 0.0, "speed": 0.3})
        assert r["type"] == "state" and r["echo"] == seq
        run(clock, agent, 0.1)
    r = exchange(agent, pc, addr, {"v": 3, "type": "poll", "session": 1, "seq": seq + 1, "t_agent": 0.0})
    assert abs(r["vel"][1] - 0.3) < 0.03, r
    assert abs(r["vel"][0]) < 1e-9
    # Odometry along the heading from the start pose: about 0.8 m north in 3 s.
    assert r["pos"][0] == 1.8 and 0.6 < r["pos"][1] < 0.95, r
    assert all(abs(c[0]) <= 0.3 for c in car.commands), "throttle beyond the PWM limit"
    assert any(c[0] > 0.0 for c in car.commands)


def test_the_watchdog_on_the_car_holds_it_still_without_commands():
    clock, car, agent, addr, pc, logs = setup()
    exchange(agent, pc, addr, {"v": 3, "type": "command", "session": 1, "seq": 1, "t_agent": 0.0, "speed": 0.5})
    run(clock, agent, 0.4)
    assert car.commands[-1][0] > 0.0 and not agent.watchdog_tripped
    run(clock, agent, 0.2)  # 0.6 s since the command: past the 0.5 s watchdog
    assert agent.watchdog_tripped
    assert car.commands[-1][0] == 0.0
    assert any("holding still" in m for m in logs), logs
    run(clock, agent, 2.0)
    assert all(c[0] == 0.0 for c in car.commands[-200:]), "throttle while the watchdog holds"
    assert car.speed == 0.0
    # Polls are not heartbeats: the car stays put.
    r = exchange(agent, pc, addr, {"v": 3, "type": "poll", "session": 1, "seq": 2, "t_agent": 0.0})
    run(clock, agent, 0.5)
    assert car.commands[-1][0] == 0.0 and r["vel"] == [0.0, 0.0]
    # A fresh command releases it.
    exchange(agent, pc, addr, {"v": 3, "type": "command", "session": 1, "seq": 3, "t_agent": 0.0, "speed": 0.3})
    run(clock, agent, 0.1)
    assert not agent.watchdog_tripped and car.commands[-1][0] > 0.0


def test_wrong_versions_old_commands_and_garbage_are_refused_and_change_nothing():
    clock, car, agent, addr, pc, logs = setup()
    r = exchange(agent, pc, addr, {"v": 3, "type": "command", "session": 1, "seq": 5, "t_agent": 0.0, "speed": 0.2})
    assert r["type"] == "state"
    r = exchange(agent, pc, addr, {"v": 2, "type": "command", "seq": 6, "t_agent": 0.0, "speed": 1.5})
    assert r["type"] == "error" and "version 2" in r["why"]
    r = exchange(agent, pc, addr, {"v": 3, "type": "command", "session": 1, "seq": 4, "t_agent": 0.0, "speed": 1.5})
    assert r["type"] == "error" and "out of order" in r["why"]
    r = exchange(agent, pc, addr, b"{not json")
    assert r["type"] == "error" and "not JSON" in r["why"]
    r = exchange(agent, pc, addr, {"v": 3, "type": "command", "session": 1, "seq": 7, "t_agent": 0.0, "speed": "fast"})
    assert r["type"] == "error"
    r = exchange(agent, pc, addr, {"v": 3, "type": "teleport", "seq": 8})
    assert r["type"] == "error"
    assert agent.target == 0.2 and agent.refused == 5
    assert any("version 2" in m for m in logs)


def test_a_restarted_agent_takes_over_at_once_and_an_older_one_is_refused():
    clock, car, agent, addr, pc, logs = setup()
    for seq in range(1, 51):
        r = exchange(agent, pc, addr, {"v": 3, "type": "command", "session": 10, "seq": seq, "t_agent": 0.0, "speed": 0.1})
        assert r["type"] == "state" and r["session"] == agent.session
    # The PC's agent restarts: a newer session, numbering from 1 again.
    r = exchange(agent, pc, addr, {"v": 3, "type": "command", "session": 20, "seq": 1, "t_agent": 0.0, "speed": 0.3})
    assert r["type"] == "state" and agent.target == 0.3
    assert any("takes over" in m for m in logs)
    # The old one, still alive somewhere: refused while the new one commands...
    r = exchange(agent, pc, addr, {"v": 3, "type": "command", "session": 10, "seq": 51, "t_agent": 0.0, "speed": 0.0})
    assert r["type"] == "error" and "older than the agent" in r["why"] and agent.target == 0.3
    # ...and stays refused once the new one falls silent (a replay of the old one's).
    run(clock, agent, 2.0)
    r = exchange(agent, pc, addr, {"v": 3, "type": "command", "session": 10, "seq": 52, "t_agent": 0.0, "speed": 2.0})
    assert r["type"] == "error" and "older than the agent" in r["why"] and agent.target == 0.0
    # ...and a command without a session is refused.
    r = exchange(agent, pc, addr, {"v": 3, "type": "command", "seq": 2, "t_agent": 0.0, "speed": 0.0})
    assert r["type"] == "error" and "no session" in r["why"]


def test_a_datagram_without_the_cars_seal_is_dropped_unanswered_and_never_drives_it():
    clock, car, agent, addr, pc, logs = setup()
    exchange(agent, pc, addr, {"v": 3, "type": "command", "session": 10, "seq": 1, "t_agent": 0.0, "speed": 0.0})
    # The attack on version 2: the largest session, at 2 m/s; unsealed, sealed with another
    # key, and with a seal that does not match the message.
    take_over = json.dumps({"v": 3, "type": "command", "session": 2**64 - 1, "seq": 1, "t_agent": 0.0,
                            "car": agent.session, "speed": 2.0}).encode()
    forged = qa.seal(KEY, take_over).replace(b'"speed": 2.0', b'"speed": 2.5')
    pc.settimeout(0.2)
    for d in [take_over, qa.seal(bytes(32), take_over), forged]:
        pc.sendto(d, addr)
        agent.step()
        try:
            pc.recv(4096)
            assert False, "an unsealed datagram was answered"
        except socket.timeout:
            pass
    assert agent.unsealed == 3 and agent.target == 0.0
    assert any("without this car's seal" in m for m in logs), logs
    # A command for an earlier run of this car's agent (a recording replayed): refused.
    pc.settimeout(1.0)
    r = exchange(agent, pc, addr, {"v": 3, "type": "command", "session": 10, "seq": 2, "t_agent": 0.0,
                                   "car": agent.session - 1, "speed": 2.0})
    assert r["type"] == "error" and "car session" in r["why"] and agent.target == 0.0
    # The real agent still drives it.
    r = exchange(agent, pc, addr, {"v": 3, "type": "command", "session": 10, "seq": 3, "t_agent": 0.0, "speed": 0.3})
    assert r["type"] == "state" and agent.target == 0.3


def test_a_key_file_must_hold_enough_hex(tmp_path):
    good = tmp_path / "good.key"
    good.write_text(bytes(range(32)).hex() + "\n")
    assert qa.load_key(str(good)) == bytes(range(32))
    for text, why in [("abcd", "at least 32"), ("zz" * 32, "not hex")]:
        bad = tmp_path / "bad.key"
        bad.write_text(text)
        try:
            qa.load_key(str(bad))
            assert False, text
        except SystemExit as e:
            assert why in str(e), e


def test_the_lidar_stops_it_for_something_close_ahead():
    lidar = QCarLidar()
    clock, car, agent, addr, pc, _ = setup(lidar)
    for seq in range(1, 11):
        exchange(agent, pc, addr, {"v": 3, "type": "command", "session": 1, "seq": seq, "t_agent": 0.0, "speed": 0.3})
        run(clock, agent, 0.1)
    assert car.speed > 0.2
    lidar.distances[2] = 0.2  # 2 degrees off the nose, 0.2 m
    for seq in range(11, 31):
        exchange(agent, pc, addr, {"v": 3, "type": "command", "session": 1, "seq": seq, "t_agent": 0.0, "speed": 0.3})
        run(clock, agent, 0.1)
    assert agent.obstacle_ahead and car.speed < 0.01


def _recorder(tmp_path, write_image=None):
    import numpy as np
    from pal.products.qcar import QCarCameras

    cams = QCarCameras(enableRight=True, enableBack=True, enableLeft=True, enableFront=True)
    # Each camera a colour of its own (BGR): right blue, rear green, left red, front white.
    for i, bgr in enumerate([(255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 255)]):
        cams.csi[i].imageData = np.full((410, 820, 3), bgr, dtype=np.uint8)
    lidar = QCarLidar()
    # One return 1 m away, 10 degrees clockwise from the front (front right).
    lidar.distances[10] = 1.0
    clock = Clock()
    pose = lambda: (1.8, 0.5, math.radians(90.0))  # noqa: E731
    kw = {} if write_image is None else {"write_image": write_image}
    rec = qa.Recorder(str(tmp_path), cams, lidar, pose, clock=clock, **kw)
    return rec, cams, clock


def test_the_recorder_writes_frames_scans_and_poses_as_leaseway_perceive_reads_them(tmp_path):
    import cv2

    rec, cams, clock = _recorder(tmp_path)
    rec.record()
    clock.t += 0.1
    rec.record()
    lines = [json.loads(l) for l in open(tmp_path / "frames.jsonl")]
    assert len(lines) == 2 and abs(lines[1]["t"] - lines[0]["t"] - 0.1) < 1e-9
    f = lines[0]
    assert f["pose"] == [1.8, 0.5, math.radians(90.0)]
    # The rig's order: front, left, rear, right (csi 3, 2, 1, 0).
    assert f["cameras"] == ["000000/front.jpg", "000000/left.jpg", "000000/rear.jpg", "000000/right.jpg"]
    want_bgr = [(255, 255, 255), (0, 0, 255), (0, 255, 0), (255, 0, 0)]
    for rel, bgr in zip(f["cameras"], want_bgr):
        img = cv2.imread(str(tmp_path / rel))
        assert img.shape == (410, 820, 3)
        assert all(abs(int(img[200, 400][c]) - bgr[c]) < 8 for c in range(3)), (rel, img[200, 400])
    # Bearings counter-clockwise in the mat frame, positive step; the return 10 degrees
    # clockwise of a car heading +y is at 80 degrees.
    s = f["scan"]
    assert s["step"] > 0 and len(s["ranges"]) == 360
    k = [i for i, r in enumerate(s["ranges"]) if r and r > 0]
    assert len(k) == 1
    bearing = math.degrees(s["start"] + k[0] * s["step"])
    assert abs(bearing - 80.0) < 1.5, bearing


def test_without_opencv_frames_are_written_as_png_with_the_colours_right(tmp_path, monkeypatch):
    import cv2

    monkeypatch.setitem(sys.modules, "cv2", None)  # import cv2 now raises ImportError
    rec, _, _ = _recorder(tmp_path, write_image=qa._write_image)
    rec.record()
    monkeypatch.undo()
    data = open(tmp_path / "000000/left.jpg", "rb").read()
    assert data.startswith(b"\x89PNG")
    img = cv2.imread(str(tmp_path / "000000/left.jpg"))
    assert tuple(int(v) for v in img[10, 10]) == (0, 0, 255)


def test_a_frame_that_cannot_be_read_is_skipped_and_counted_and_recording_goes_on(tmp_path):
    import threading

    rec, cams, clock = _recorder(tmp_path)
    cams.csi[3].imageData = None  # the front camera gives nothing
    calls = []

    def write(path, img):
        calls.append(path)
        if img is None:
            raise RuntimeError("no image")

    rec.write_image = write
    stop = threading.Event()
    real_wait = stop.wait

    def wait(_):  # two periods, then stop
        clock.t += 0.1
        if rec.failed >= 2:
            stop.set()
        return real_wait(0)

    stop.wait = wait
    rec.run(stop)
    assert rec.failed == 2 and rec.frames == 0
    assert "no image" in rec.last_error
    cams.csi[3].imageData = cams.csi[0].imageData
    rec.record()
    assert rec.frames == 1
