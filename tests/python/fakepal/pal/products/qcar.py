"""A stand-in for Quanser's `pal.products.qcar` (tests only): it records every command and
answers like a QCar drive (speed follows duty with a first-order lag; the encoder counts
what it drove). Time comes from the wall clock unless a test sets `QCar.clock`."""

import math
import time

METRES_PER_COUNT = math.pi * 0.066 * (13 * 19) / (70 * 37) / (720 * 4)
# Steady speed per unit duty (the paper's k_ff = 0.1 duty per m/s), and the lag.
SPEED_PER_DUTY = 9.0
TAU_S = 0.2


class QCar:
    clock = staticmethod(time.monotonic)
    instances = []

    def __init__(self, readMode=0, frequency=500, pwmLimit=0.3, steeringBias=0):
        self.pwm_limit = pwmLimit
        self.commands = []  # (throttle, steering, LEDs) as given
        self.speed = 0.0
        self.distance = 0.0
        self.motorTach = [0.0]
        self.motorEncoder = [0]
        self.motorCurrent = [0.0]
        self.batteryVoltage = [12.3]
        self.last = None
        self.terminated = False
        QCar.instances.append(self)

    def read_write_std(self, throttle=0.0, steering=0.0, LEDs=None):
        self.commands.append((throttle, steering, list(LEDs or [])))
        duty = max(-self.pwm_limit, min(self.pwm_limit, throttle))
        now = QCar.clock()
        dt = 0.01 if self.last is None else max(0.0, now - self.last)
        self.last = now
        self.speed += (SPEED_PER_DUTY * duty - self.speed) * min(1.0, dt / TAU_S)
        if duty == 0.0 and abs(self.speed) < 0.01:
            self.speed = 0.0
        self.distance += self.speed * dt
        self.motorTach = [self.speed]
        self.motorEncoder = [int(round(self.distance / METRES_PER_COUNT))]

    def terminate(self):
        self.terminated = True


class QCarLidar:
    """Returns whatever a test put in `distances` (angles on a 1 degree grid)."""

    def __init__(self, numMeasurements=384, **_):
        self.angles = [math.radians(i) for i in range(360)]
        self.distances = [0.0] * 360

    def read(self):
        return None


class Camera2D:
    """One CSI camera: `imageData` is whatever a test put there (BGR uint8, 410 x 820 x 3)."""

    def __init__(self, frameWidth=820, frameHeight=410, **_):
        self.imageData = None
        self.reads = 0

    def read(self):
        self.reads += 1
        return True


class QCarCameras:
    """The four CSI cameras in QCarCameras' order (right 0, rear 1, left 2, front 3)."""

    def __init__(self, frameWidth=820, frameHeight=410, frameRate=30, enableRight=False, enableBack=False,
                 enableLeft=False, enableFront=False):
        enable = [enableRight, enableBack, enableLeft, enableFront]
        self.csi = [Camera2D(frameWidth, frameHeight) if e else None for e in enable]
        self.csiRight, self.csiBack, self.csiLeft, self.csiFront = self.csi

    def readAll(self):
        for c in self.csi:
            if c is not None:
                c.read()
