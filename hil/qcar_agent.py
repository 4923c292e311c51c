#!/usr/bin/env python3
"""leaseway's agent on a physical QCar (runs on the car's Jetson, next to Quanser's `pal`).

It closes the car's own loops locally and talks to `leaseway agent --qcar-udp CAR:11002`
over leaseway's on-car protocol, version 3 (hil/PROTOCOL.md), every datagram sealed with
HMAC-SHA256 under the car's own key (`leaseway car-key FILE` makes one; the PC's agent has
the same file):

- 100 Hz: read the drive (`QCar.read_write_std`: `motorTach` speed, `motorEncoder`
  counts), integrate odometry along the known heading from the start pose, run the
  paper's speed controller (duty = k_ff v + k_p e + k_i sum e dt, clipped to the PWM
  limit), steer straight with a trim;
- answer every sealed `poll` and `command` datagram with the car's `state`; drop, unanswered,
  any datagram without the key's seal; follow one agent's session (a restarted agent, with
  a newer session, takes over at once; an older session never drives the car again, nor a
  command for an earlier run of this agent);
- watchdog ON THE CAR: with no valid command for --watchdog seconds (the PC, the
  network or leaseway died) the target is 0 and the throttle is cut: the car holds
  still until a fresh command arrives;
- optional (--lidar): `QCarLidar`; a return closer than --stop-distance in the
  +-15 degree sector ahead stops the car whatever it was told;
- optional (--record DIR): the four CSI frames, the lidar scan and the pose at 10 Hz on a
  thread of its own, for `leaseway perceive DIR` (the real detector on the car's frames).

Usage on the car: python3 qcar_agent.py --key-file car.key --start 1.8,0 --heading 90 [--port 11002]
"""

import argparse
import hashlib
import hmac
import json
import math
import os
import socket
import sys
import threading
import time

VERSION = 3
MIN_KEY_BYTES = 32
# QCar 1 drive: 720 counts/rev x4 quadrature, pinion/spur (13*19)/(70*37), 0.066 m tires.
METRES_PER_COUNT = math.pi * 0.066 * (13 * 19) / (70 * 37) / (720 * 4)


def load_key(path):
    """The car's key from its file (hex, as `leaseway car-key` writes it)."""
    with open(path) as f:
        text = f.read().strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise SystemExit(f"qcar_agent: car key {path}: not hex (make one with `leaseway car-key FILE`)")
    if len(key) < MIN_KEY_BYTES:
        raise SystemExit(f"qcar_agent: car key {path}: {len(key)} bytes, at least {MIN_KEY_BYTES} needed")
    return key


def seal(key, body):
    """A datagram: the message, a newline, the hex HMAC-SHA256 of the message."""
    return body + b"\n" + hmac.new(key, body, hashlib.sha256).hexdigest().encode()


def unseal(key, data):
    """The message of a datagram sealed with `key`, or None."""
    body, nl, tag = data.rpartition(b"\n")
    if not nl:
        return None
    good = hmac.new(key, body, hashlib.sha256).hexdigest().encode()
    return body if hmac.compare_digest(good, tag) else None


class SpeedController:
    """The paper's feed-forward plus PI speed loop, with anti-windup."""

    def __init__(self, k_ff=0.1, k_p=0.2, k_i=0.2, pwm_limit=0.3):
        self.k_ff, self.k_p, self.k_i, self.limit = k_ff, k_p, k_i, pwm_limit
        self.integral = 0.0

    def duty(self, target, measured, dt):
        if target == 0.0 and abs(measured) < 0.02:
            # A parked car must not creep on a remembered error.
            self.integral = 0.0
            return 0.0
        e = target - measured
        ff = self.k_ff * target
        unclipped = ff + self.k_p * e + self.k_i * (self.integral + e * dt)
        if abs(unclipped) < self.limit or math.copysign(1, unclipped) != math.copysign(1, e):
            self.integral += e * dt
        out = ff + self.k_p * e + self.k_i * self.integral
        return max(-self.limit, min(self.limit, out))

    def reset(self):
        self.integral = 0.0


class CarAgent:
    """One car: its drive, its odometry, its link. `step()` is one 100 Hz period."""

    def __init__(self, qcar, sock, key, start, heading_deg, watchdog_s=0.5, steering_trim=0.0,
                 lidar=None, stop_distance=0.3, clock=time.monotonic, log=None):
        self.qcar, self.sock, self.clock = qcar, sock, clock
        self.key = key
        self.start = start
        h = math.radians(heading_deg)
        self.heading = h
        self.dir = (math.cos(h), math.sin(h))
        self.watchdog_s = watchdog_s
        self.trim = steering_trim
        self.lidar, self.stop_distance = lidar, stop_distance
        self.ctrl = SpeedController()
        self.log = log or (lambda msg: print(msg, file=sys.stderr))
        self.epoch = clock()
        self.target = 0.0
        # This run's session (its start, microseconds since the Unix epoch: it orders
        # restarts, nothing else) and the agent session it follows.
        self.session = int(time.time() * 1e6)
        self.follow_session = 0
        self.last_command_seq = 0
        self.last_command_at = None
        self.state_seq = 0
        self.counts0 = None
        self.s = 0.0
        self.speed = 0.0
        self.last_t = None
        self.watchdog_tripped = True
        self.obstacle_ahead = False
        self.refused = 0
        # Datagrams without the key's seal: dropped unanswered.
        self.unsealed = 0

    def pose(self):
        """(x, y, heading) on the mat from odometry."""
        return (self.start[0] + self.s * self.dir[0], self.start[1] + self.s * self.dir[1], self.heading)

    # --- the protocol -------------------------------------------------------------
    def state(self, echo, held_s):
        self.state_seq += 1
        pos = [self.start[0] + self.s * self.dir[0], self.start[1] + self.s * self.dir[1]]
        vel = [self.speed * self.dir[0], self.speed * self.dir[1]]
        return {"v": VERSION, "type": "state", "session": self.session, "seq": self.state_seq, "t_car": self.clock() - self.epoch,
                "pos": pos, "vel": vel, "heading": self.heading, "echo": echo, "held_s": held_s}

    def handle(self, data, now):
        """Answers one datagram; returns the reply (a dict), or None for one not sealed
        with the car's key (dropped, counted, unanswered)."""
        body = unseal(self.key, data)
        if body is None:
            self.unsealed += 1
            if self.unsealed in (1, 10, 100, 1000) or self.unsealed % 10000 == 0:
                self.log(f"qcar_agent: dropped {self.unsealed} datagram(s) without this car's seal")
            return None
        try:
            msg = json.loads(body)
        except ValueError as e:
            self.refused += 1
            return {"v": VERSION, "type": "error", "echo": 0, "why": f"not JSON: {e}"}
        if not isinstance(msg, dict) or "v" not in msg:
            self.refused += 1
            return {"v": VERSION, "type": "error", "echo": 0, "why": "no protocol version \"v\""}
        seq = msg.get("seq", 0) if isinstance(msg.get("seq", 0), int) else 0
        if msg["v"] != VERSION:
            self.refused += 1
            self.log(f"qcar_agent: refused a message of protocol version {msg['v']} (this car speaks {VERSION})")
            return {"v": VERSION, "type": "error", "echo": seq, "why": f"protocol version {msg['v']}, this side speaks {VERSION}"}
        kind = msg.get("type")
        if kind == "command":
            speed = msg.get("speed")
            if not isinstance(speed, (int, float)) or isinstance(speed, bool) or not math.isfinite(speed):
                self.refused += 1
                return {"v": VERSION, "type": "error", "echo": seq, "why": "speed is not a number"}
            session = msg.get("session")
            if not isinstance(session, int) or isinstance(session, bool):
                self.refused += 1
                return {"v": VERSION, "type": "error", "echo": seq, "why": "no session"}
            if msg.get("car") != self.session:
                # A command for an earlier run of this agent (a recording replayed).
                self.refused += 1
                return {"v": VERSION, "type": "error", "echo": seq,
                        "why": f"for car session {msg.get('car')}, this car's is {self.session}"}
            if session != self.follow_session:
                if session < self.follow_session:
                    # Two agents on one car, or a dead one's commands replayed: the newest drives.
                    self.refused += 1
                    return {"v": VERSION, "type": "error", "echo": seq,
                            "why": f"session {session} is older than the agent this car follows ({self.follow_session}); ignored"}
                if self.follow_session:
                    self.log(f"qcar_agent: a new agent session {session} takes over")
                self.follow_session, self.last_command_seq = session, 0
            if seq <= self.last_command_seq:
                # UDP reorders: an older command must not undo a newer one.
                self.refused += 1
                return {"v": VERSION, "type": "error", "echo": seq,
                        "why": f"command {seq} out of order (newest {self.last_command_seq}); ignored"}
            self.last_command_seq = seq
            self.last_command_at = now
            self.target = max(0.0, min(2.0, float(speed)))
            if self.watchdog_tripped:
                self.log(f"qcar_agent: commands again (speed {self.target:.2f} m/s)")
            self.watchdog_tripped = False
        elif kind != "poll":
            self.refused += 1
            return {"v": VERSION, "type": "error", "echo": seq, "why": f"a car does not take {kind!r}"}
        return self.state(seq, self.clock() - now)

    # --- one period -----------------------------------------------------------------
    def step(self):
        now = self.clock()
        # Every datagram waiting, answered at once.
        while True:
            try:
                data, addr = self.sock.recvfrom(2048)
            except (BlockingIOError, socket.timeout):
                break
            reply = self.handle(data, now)
            if reply is not None:
                self.sock.sendto(seal(self.key, json.dumps(reply).encode()), addr)
        # The watchdog: nothing heard for too long, hold still.
        if self.last_command_at is None or now - self.last_command_at > self.watchdog_s:
            if not self.watchdog_tripped:
                self.log(f"qcar_agent: no command for {self.watchdog_s} s: holding still")
            self.watchdog_tripped = True
            self.target = 0.0
        if self.lidar is not None:
            self.obstacle_ahead = self.front_blocked()
        target = 0.0 if self.obstacle_ahead else self.target
        dt = 0.01 if self.last_t is None else max(1e-4, now - self.last_t)
        self.last_t = now
        throttle = 0.0 if self.watchdog_tripped else self.ctrl.duty(target, self.speed, dt)
        if self.watchdog_tripped:
            self.ctrl.reset()
        leds = [0, 0, 0, 0, 1 if throttle < 0 or target == 0.0 else 0, 1 if throttle < 0 else 0, 0, 0]
        self.qcar.read_write_std(throttle=throttle, steering=self.trim, LEDs=leds)
        counts = int(self.qcar.motorEncoder[0])
        if self.counts0 is None:
            self.counts0 = counts
        self.s = (counts - self.counts0) * METRES_PER_COUNT
        self.speed = float(self.qcar.motorTach[0]) if hasattr(self.qcar.motorTach, "__len__") else float(self.qcar.motorTach)
        return throttle

    def front_blocked(self):
        self.lidar.read()
        for a, d in zip(self.lidar.angles, self.lidar.distances):
            # RPLIDAR angles run clockwise from the front; 0 = invalid.
            if d > 0.05 and d < self.stop_distance and (a < math.radians(15) or a > math.radians(345)):
                return True
        return False


class Recorder:
    """--record DIR: at --record-rate, the four CSI frames, the lidar scan and the odometry
    pose, in the layout `leaseway perceive DIR` reads (crates/detector/src/recording.rs):
    DIR/frames.jsonl, one line a frame, and DIR/NNNNNN/{front,left,rear,right}.jpg.
    Runs on its own thread: camera reads and JPEG writes never delay the 100 Hz loop."""

    # The rig's order (front, left, rear, right) in QCarCameras' csi list (right 0, rear 1,
    # left 2, front 3 on a QCar 1).
    ORDER = (("front", 3), ("left", 2), ("rear", 1), ("right", 0))

    def __init__(self, out_dir, cameras, lidar, pose, rate_hz=10.0, clock=time.monotonic, write_image=None,
                 read_lidar=True):
        self.dir, self.cameras, self.lidar, self.pose = out_dir, cameras, lidar, pose
        self.read_lidar = read_lidar
        self.period = 1.0 / rate_hz
        self.clock = clock
        self.epoch = clock()
        self.write_image = write_image or _write_image
        self.frames = 0
        self.failed = 0
        self.last_error = None
        os.makedirs(out_dir, exist_ok=True)
        self.index = open(os.path.join(out_dir, "frames.jsonl"), "a", encoding="utf-8")

    def record(self):
        """One frame: read the sensors, write the images and the index line."""
        self.cameras.readAll()
        if self.read_lidar:
            self.lidar.read()
        x, y, heading = self.pose()
        t = self.clock() - self.epoch
        sub = f"{self.frames:06d}"
        os.makedirs(os.path.join(self.dir, sub), exist_ok=True)
        names = []
        for name, i in self.ORDER:
            cam = self.cameras.csi[i]
            if cam is None:
                raise RuntimeError(f"camera {name} (csi {i}) is not enabled")
            rel = f"{sub}/{name}.jpg"
            self.write_image(os.path.join(self.dir, rel), cam.imageData)
            names.append(rel)
        # RPLIDAR angles run clockwise from the front on a regular grid; the recording
        # wants bearings counter-clockwise in the mat frame with a positive step.
        a = [float(v) for v in self.lidar.angles]
        d = [float(v) for v in self.lidar.distances]
        n = len(a)
        if n < 2:
            raise RuntimeError(f"lidar scan of {n} points")
        step = (a[-1] - a[0]) / (n - 1)
        ranges = [None if math.isnan(r) else r for r in reversed(d)]
        line = {"t": t, "pose": [x, y, heading],
                "scan": {"start": heading - a[-1], "step": step, "ranges": ranges}, "cameras": names}
        self.index.write(json.dumps(line) + "\n")
        self.index.flush()
        self.frames += 1

    def run(self, stop):
        """Records every period until `stop` (a threading.Event) is set."""
        nxt = self.clock()
        while not stop.is_set():
            try:
                self.record()
            except Exception as e:  # a bad read skips the frame; the car drives on
                self.failed += 1
                self.last_error = str(e)
                print(f"qcar_agent: recording: frame skipped: {e}", file=sys.stderr)
            nxt += self.period
            stop.wait(max(0.0, nxt - self.clock()))


def _write_image(path, bgr):
    """JPEG through OpenCV (on the car's image); without it, PNG through numpy + zlib."""
    try:
        import cv2
        if not cv2.imwrite(path, bgr):
            raise RuntimeError(f"cannot write {path}")
        return
    except ImportError:
        pass
    import struct
    import zlib
    import numpy as np
    rgb = np.ascontiguousarray(np.asarray(bgr, dtype=np.uint8)[:, :, ::-1])
    h, w = rgb.shape[:2]
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))

    def chunk(kind, data):
        c = kind + data
        return struct.pack(">I", len(data)) + c + struct.pack(">I", zlib.crc32(c) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    # (The name keeps .jpg so the index does not depend on OpenCV; readers sniff the format.)
    with open(path, "wb") as f:
        f.write(png)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--key-file", required=True,
                   help="the car's key (hex; `leaseway car-key FILE` makes one, and the PC's "
                        "`leaseway agent --car-key` has the same file)")
    p.add_argument("--port", type=int, default=11002, help="UDP port of the on-car protocol")
    p.add_argument("--bind", default="127.0.0.1",
                   help="address to listen on (default loopback; on the car, the address of "
                        "the interface the lab PC reaches it on, e.g. its Wi-Fi address)")
    p.add_argument("--start", default="1.8,0", help="start pose X,Y on the mat, metres")
    p.add_argument("--heading", type=float, default=90.0, help="degrees, 0 = +x, 90 = +y")
    p.add_argument("--watchdog", type=float, default=0.5, help="hold still after this long without a command, s")
    p.add_argument("--steering-trim", type=float, default=0.0, help="rad, to drive straight")
    p.add_argument("--lidar", action="store_true", help="stop for returns closer than --stop-distance ahead")
    p.add_argument("--stop-distance", type=float, default=0.3)
    p.add_argument("--rate", type=float, default=100.0, help="loop rate, Hz")
    p.add_argument("--record", metavar="DIR", help="record camera frames, lidar scans and poses for `leaseway perceive DIR`")
    p.add_argument("--record-rate", type=float, default=10.0, help="frames per second recorded, Hz")
    a = p.parse_args(argv)
    from pal.products.qcar import QCar  # Quanser's library, on the car

    lidar = None
    if a.lidar:
        from pal.products.qcar import QCarLidar
        lidar = QCarLidar(numMeasurements=384)
    key = load_key(a.key_file)
    x, y = (float(v) for v in a.start.split(","))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((a.bind, a.port))
    sock.setblocking(False)
    qcar = QCar(readMode=0, frequency=500, pwmLimit=0.3)
    agent = CarAgent(qcar, sock, key, (x, y), a.heading, a.watchdog, a.steering_trim, lidar, a.stop_distance)
    print(f"qcar_agent: protocol v{VERSION} (sealed) on udp {a.bind}:{a.port}, start ({x}, {y}) heading {a.heading} deg, "
          f"watchdog {a.watchdog} s", file=sys.stderr)
    recorder, stop = None, threading.Event()
    if a.record:
        from pal.products.qcar import QCarCameras, QCarLidar
        cameras = QCarCameras(frameWidth=820, frameHeight=410, frameRate=30,
                              enableRight=True, enableBack=True, enableLeft=True, enableFront=True)
        scan = lidar if lidar is not None else QCarLidar(numMeasurements=384)
        # With --lidar the control loop reads the lidar; the recorder takes its last scan.
        recorder = Recorder(a.record, cameras, scan, agent.pose, a.record_rate, read_lidar=lidar is None)
        threading.Thread(target=recorder.run, args=(stop,), daemon=True).start()
        print(f"qcar_agent: recording to {a.record} at {a.record_rate} Hz", file=sys.stderr)
    period = 1.0 / a.rate
    nxt = time.monotonic()
    try:
        while True:
            agent.step()
            nxt += period
            time.sleep(max(0.0, nxt - time.monotonic()))
    except KeyboardInterrupt:
        pass
    finally:
        stop.set()
        qcar.read_write_std(throttle=0.0, steering=0.0, LEDs=[0] * 8)
        if hasattr(qcar, "terminate"):
            qcar.terminate()


if __name__ == "__main__":
    main()
