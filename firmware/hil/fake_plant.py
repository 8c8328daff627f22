#!/usr/bin/env python3
"""hil/fake_plant.py [LOG] — a scripted stand-in for the Rust plant, to test the harness's plant
channel (docs/hardware.md, protocol version 1) without Rust. Not a model: the encoders follow a
fixed ramp from a non-zero start (pitch -4 + t_ms/10 counts, yaw 7 - t_ms/20), and every 9 ms
it reports a fixed IMU sample (gyro 1.5, -2.25, 3 deg/s; accel 0.5, -0.25, 9.81 m/s^2; mag 20,
-5, -40 uT). It appends the duties of every STEP to LOG. Must not be used as a plant model."""
import sys

log = open(sys.argv[1], "w") if len(sys.argv) > 1 else None
print("DTRAS-PLANT 1 fake=1", flush=True)
next_imu = 0
for line in sys.stdin:
    f = line.split()
    if len(f) != 6 or f[0] != "STEP":
        print(f"fake_plant: bad line {line!r}", file=sys.stderr)
        sys.exit(2)
    t_us = int(f[1])
    if log:
        log.write(" ".join(f[1:]) + "\n")
        log.flush()
    t_ms = t_us // 1000
    fresh = 0
    if t_us >= next_imu:
        fresh = 1
        next_imu += 9000
    print(f"STATE {t_us} {-4 + t_ms // 10} {7 - t_ms // 20} {fresh} 1.5 -2.25 3 0.5 -0.25 9.81 20 -5 -40", flush=True)
