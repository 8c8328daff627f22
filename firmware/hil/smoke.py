#!/usr/bin/env python3
"""hil/smoke.py — smoke test of the firmware in the loop: python3 hil/smoke.py atmega2560|atmega128

Starts `hil/run MCU --plant none --trace-pins FILE`, reads the pty path from its first stdout
line (as a client of `dtras emulate` would), and checks over the pty: Hello -> HelloAck,
telemetry streaming with the IMU at rest, wrong-magic Arm refused, Arm, SetDuties reaching the
PWM pins (pulse widths measured by the harness), the duty ceiling at the pins, bad and
unknown frames, and the watchdog cutting the outputs within 100 ms of the last command.
Exits non-zero on the first failure. Plain os/termios: no pyserial needed.
Must not leave the harness running (it is killed on exit).
"""
import os
import select
import subprocess
import sys
import tempfile
import termios
import time
import tty

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tools"))
import dtras_link as L  # noqa: E402

FAILS = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what, flush=True)
    if not cond:
        FAILS.append(what)
    return cond


class Link:
    def __init__(self, path):
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self.fd)
        a = termios.tcgetattr(self.fd)
        a[3] &= ~termios.ECHO
        termios.tcsetattr(self.fd, termios.TCSANOW, a)
        self.dec = L.Decoder()
        self.seq = 0
        self.msgs = []  # (wall time, name, seq, fields)
        self.fed = []   # wall times of the frames that feed the watchdog

    def send(self, name, *fields):
        s = self.seq
        os.write(self.fd, L.encode(name, s, *fields))
        if name in ("SetDuties", "Heartbeat", "Arm"):
            self.fed.append(time.monotonic())
        self.seq = (self.seq + 1) & 0xFF
        return s

    def send_raw(self, data):
        os.write(self.fd, data)

    def pump(self, seconds):
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return
            r, _, _ = select.select([self.fd], [], [], left)
            if r:
                data = os.read(self.fd, 4096)
                now = time.monotonic()
                for m in self.dec.feed(data):
                    self.msgs.append((now, *m))

    def wait_for(self, name, seconds, pred=lambda f: True):
        end = time.monotonic() + seconds
        start = len(self.msgs)
        while time.monotonic() < end:
            self.pump(0.01)
            for m in self.msgs[start:]:
                if m[1] == name and pred(m[3]):
                    return m
        return None

    def hello(self):
        """Hello, repeated every 200 ms until answered (as the PC does), for up to 2 s."""
        for _ in range(10):
            self.send("Hello", 2)
            ack = self.wait_for("HelloAck", 0.2)
            if ack:
                return ack
        return None

    def pump_mcu(self, seconds, wall_limit=10.0):
        """Pump until `seconds` of MCU time (telemetry mcu_time_us) have passed: the simulation
        pauses when the host starves it, so wall time is not the rig's time."""
        def now_mcu():
            tl = self.telemetry()
            return tl[-1][3][0] if tl else None
        self.pump(0.002)
        t0 = now_mcu()
        end = time.monotonic() + wall_limit
        while time.monotonic() < end:
            self.pump(0.005)
            t = now_mcu()
            if t0 is None:
                t0 = t
            elif t is not None and ((t - t0) & 0xFFFFFFFF) >= seconds * 1e6:
                return

    def telemetry(self, since=0):
        return [m for m in self.msgs[since:] if m[1] == "Telemetry"]


def T(fields):
    """Telemetry fields as a dict."""
    names = ["t_us", "enc_p", "enc_y", "gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz",
             "d0", "d1", "d2", "d3", "status", "faults", "echo"]
    return dict(zip(names, fields))


def read_pins(path):
    rows = []
    with open(path) as f:
        for line in f:
            v = [int(x) for x in line.split()]
            if len(v) == 9:
                rows.append(v)
    return rows


def armed_phase(link, pins):
    """Arm, duties at the pins, ceiling, bad/unknown frames, watchdog. Returns (checks,
    stalled): stalled when the watchdog tripped while we were still commanding, i.e. this
    process was descheduled for > 100 ms (the firmware was right to cut)."""
    res = []

    def chk(cond, what):
        res.append((bool(cond), what))
        return bool(cond)

    start = len(link.msgs)
    link.fed = []
    link.send("SetDuties", 0, 0, 0, 0)
    link.send("Arm", L.ARM_MAGIC)
    st = link.wait_for("Status", 0.5, lambda f: f[2] == 3 and f[0] & 1)
    chk(st is not None and st[3][1] & 4 == 0, f"Arm -> armed, bit 2 cleared: {st and st[3]}")
    # Duties at the pins, sent at 200 Hz for 0.3 s.
    want = (6000, 5500, 5200, 7000)
    for _ in range(60):
        link.send("SetDuties", *want)
        link.pump(0.005)
    tl = [T(m[3]) for m in link.telemetry(len(link.msgs) - 20)]
    chk(bool(tl) and (tl[-1]["d0"], tl[-1]["d1"], tl[-1]["d2"], tl[-1]["d3"]) == want and tl[-1]["status"] & 1,
          f"telemetry echoes the duties: {tl and (tl[-1]['d0'], tl[-1]['d1'], tl[-1]['d2'], tl[-1]['d3'])}")
    rows = read_pins(pins)
    chk(any(all(abs(r[1 + i] - want[i]) <= 3 for i in range(4)) for r in rows),
          f"PWM pins carry them (pulse us x 5): {rows[-1][1:5] if rows else None}")
    # Ceiling: 8000 -> 7400 at the pins, status bit 2.
    for _ in range(40):
        link.send("SetDuties", 8000, 5000, 5000, 12000)
        link.pump(0.005)
    tl = [T(m[3]) for m in link.telemetry(len(link.msgs) - 10)]
    chk(bool(tl) and tl[-1]["d0"] == 7400 and tl[-1]["d3"] == 7400 and tl[-1]["status"] & 4,
          f"ceiling 74 % with status bit 2: {tl and (tl[-1]['d0'], tl[-1]['d3'], tl[-1]['status'])}")
    rows = read_pins(pins)
    chk(bool(rows) and abs(rows[-1][1] - 7400) <= 3 and abs(rows[-1][4] - 7400) <= 3,
          f"ceiling at the pins: {rows[-1][1:5] if rows else None}")
    # A bad frame sets bit 1 in the next telemetry; an unknown type with a good CRC does not.
    n0 = len(link.msgs)
    link.send("SetDuties", 5000, 5000, 5000, 5000)
    bad = bytearray(L.encode("Heartbeat", 99, 1234))
    bad[2] ^= 0x01
    link.send_raw(bytes(bad))
    link.pump_mcu(0.01)
    chk(any(T(m[3])["faults"] & 2 for m in link.telemetry(n0)), "bad frame -> fault bit 1")
    link.send("SetDuties", 5000, 5000, 5000, 5000)
    link.pump_mcu(0.01)
    n0 = len(link.msgs)
    link.send_raw(L.frame_of(L.body_of(0x42, 200, b"\x01\x02\x03")))
    link.send("SetDuties", 5000, 5000, 5000, 5000)
    link.pump_mcu(0.02)
    tl = [T(m[3]) for m in link.telemetry(n0)]
    chk(bool(tl) and not any(t["faults"] & 2 for t in tl[1:]) and all(t["echo"] != 200 for t in tl),
          "unknown type with a good CRC: ignored (no bit 1, not echoed)")
    # Watchdog: last command, then silence.
    last = link.send("SetDuties", 6000, 6000, 6000, 6000)
    link.pump_mcu(0.3)
    tl = [T(m[3]) for m in link.telemetry(start)]  # seq wraps at 256: only this attempt
    got = [t for t in tl if t["echo"] == last]
    cut = [t for t in got if not t["status"] & 1]
    if chk(bool(got) and bool(cut), "watchdog disarmed the rig after the commands stopped"):
        t_cmd = got[0]["t_us"]  # the first telemetry after the command arrived (<= 2 ms later)
        t_cut = cut[0]["t_us"]  # the first telemetry after the cut (<= 2 ms later)
        chk(96_000 <= t_cut - t_cmd <= 104_000, f"cut {t_cut - t_cmd} us after the last command (100 ms +- a telemetry period)")
        chk(cut[0]["faults"] & 1 and (cut[0]["d0"], cut[0]["d3"]) == (0, 0), f"fault bit 0, duties 0: {cut[0]}")
        rows = read_pins(pins)
        z = [r for r in rows if r[1:5] == [0, 0, 0, 0]]
        if chk(bool(z), "the PWM pins go quiet"):
            last_edge = max(z[-1][5:9])
            chk(last_edge - t_cut <= 3000, f"last pulse edge {last_edge - t_cut} us after the cut's telemetry (<= one 2.5 ms ESC frame)")
    feeding = [T(m[3]) for m in link.telemetry(start)]
    # From the first armed frame (bit 0 of an earlier attempt is cleared by this Arm) to the
    # final command's telemetry, any watchdog bit means we stalled.
    armed_at = next((i for i, t in enumerate(feeding) if t["status"] & 1), len(feeding))
    upto = [t for t in feeding[armed_at:] if t["echo"] != last]
    stalled = any(t["faults"] & 1 for t in upto)
    if stalled:
        # Only a real gap in what we sent excuses a trip: otherwise the firmware is wrong.
        fed = link.fed[:-1]
        gaps = [b - a for a, b in zip(fed, fed[1:])]
        gap = max(gaps, default=0)
        print(f"(gap at command {gaps.index(gap) if gaps else -1} of {len(fed)})", flush=True)
        print(f"(the watchdog tripped while commanding; largest gap between our commands {gap * 1000:.0f} ms)", flush=True)
        if gap < 0.090:
            res.append((False, f"watchdog tripped although commands never paused > 90 ms (max gap {gap * 1000:.0f} ms)"))
            stalled = False
    return res, stalled


def main():
    mcu = sys.argv[1] if len(sys.argv) > 1 else "atmega2560"
    pins = tempfile.NamedTemporaryFile(prefix="dtras-pins-", suffix=".txt", delete=False).name
    proc = subprocess.Popen([os.path.join(HERE, "run"), mcu, "--duration-s", "30", "--plant", "none",
                             "--trace-pins", pins], stdout=subprocess.PIPE, stderr=sys.stderr)
    try:
        path = proc.stdout.readline().decode().strip()
        check(path.startswith("/dev/"), f"{mcu}: first stdout line is the pty path ({path})")
        link = Link(path)
        link.pump(0.2)
        check(not link.telemetry(), "no telemetry before the first Hello")
        ack = link.hello()
        check(ack is not None and ack[3] == (2, 7400, 500), f"Hello -> HelloAck(2, 7400, 500): {ack and ack[3]}")
        n0 = len(link.msgs)
        link.pump_mcu(0.5)
        tl = [T(m[3]) for m in link.telemetry(n0)]
        span = (tl[-1]["t_us"] - tl[0]["t_us"]) * 1e-6 if len(tl) > 1 else 0
        rate = (len(tl) - 1) / span if span else 0
        check(490 <= rate <= 510 and len(tl) >= 200, f"telemetry streams at 500 Hz of MCU time: {rate:.1f} Hz, {len(tl)} frames")
        fresh = [t for t in tl if t["status"] & 2]
        check(abs(len(fresh) / max(len(tl), 1) - 110 / 500) < 0.03,
              f"IMU samples arrive (fresh bit in {len(fresh)} of {len(tl)} frames, UM7 at 110 Hz)")
        check(bool(fresh) and abs(fresh[-1]["az"] - 981) <= 1 and fresh[-1]["gx"] == 0,
              f"IMU at rest: accel z = {fresh and fresh[-1]['az']} (0.01 m/s^2), gyro 0")
        check(bool(fresh) and abs(fresh[-1]["mx"] - 268) <= 1 and abs(fresh[-1]["mz"] + 398) <= 1,
              f"mag in rig axes: {fresh and (fresh[-1]['mx'], fresh[-1]['my'], fresh[-1]['mz'])} (0.1 uT)")
        check(all(t["enc_p"] == 0 and t["enc_y"] == 0 for t in tl), "encoders 0 at power-up, beam at rest")
        check(all(t["status"] & 1 == 0 and (t["d0"], t["d1"], t["d2"], t["d3"]) == (0, 0, 0, 0) for t in tl),
              "disarmed at power-up, outputs 0")
        check(all(t["faults"] == 0 for t in tl[-10:]), f"no faults: {tl and tl[-1]['faults']}")
        dts = [(b["t_us"] - a["t_us"]) for a, b in zip(tl, tl[1:])]
        check(bool(dts) and all(1700 <= d <= 2300 for d in dts) and abs(sum(dts) / len(dts) - 2000) < 20,
              f"telemetry every 2 ms of MCU time: {min(dts)}..{max(dts)} us (stamped when sent)")

        # Wrong magic: refused with fault bit 2.
        link.send("Arm", 0x1234)
        st = link.wait_for("Status", 0.5)
        check(st is not None and st[3][0] & 1 == 0 and st[3][1] & 4 and st[3][2] == 3,
              f"wrong-magic Arm refused: Status {st and st[3]}")
        for attempt in range(1, 4):
            res, stalled = armed_phase(link, pins)
            if not stalled:
                break
            print(f"(attempt {attempt}: this client stalled > 100 ms and the watchdog cut, correctly; retrying)", flush=True)
            link.send("SetDuties", 0, 0, 0, 0)
            link.send("Arm", L.ARM_MAGIC)
            link.wait_for("Status", 0.5)
        for cond, what in res:
            check(cond, what)
        # Re-arm: refused while the commanded duties (6000) are above idle; bit 0 stays.
        link.send("Heartbeat", 1)
        link.send("Arm", L.ARM_MAGIC)
        st = link.wait_for("Status", 0.5)
        check(st is not None and st[3][0] & 1 == 0 and st[3][1] & 5 == 5, f"re-Arm with duties above idle refused, bit 0 kept: {st and st[3]}")
        link.send("SetDuties", 0, 0, 0, 0)
        link.send("Arm", L.ARM_MAGIC)
        st = link.wait_for("Status", 0.5, lambda f: f[0] & 1)
        check(st is not None and st[3][1] & 5 == 0, f"idle Arm succeeds and clears bits 0 and 2: {st and st[3]}")
        link.send("Disarm")
        st = link.wait_for("Status", 0.5, lambda f: f[2] == 4)
        check(st is not None and st[3][0] & 1 == 0, "Disarm answered with Status")
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
        os.unlink(pins)
    if FAILS:
        print(f"{mcu}: {len(FAILS)} check(s) failed", flush=True)
        return 1
    print(f"{mcu}: all smoke checks passed", flush=True)
    return 0


def plant_channel(mcu):
    """The plant channel with hil/fake_plant.py: encoders follow the plant's counts from their
    power-up value, IMU values survive the UM7 round trip in rig axes, duties reach the plant."""
    log = tempfile.NamedTemporaryFile(prefix="dtras-plant-", suffix=".txt", delete=False).name
    cmd = f"python3 {os.path.join(HERE, 'fake_plant.py')} {log}"
    proc = subprocess.Popen([os.path.join(HERE, "run"), mcu, "--duration-s", "30", "--plant", cmd],
                            stdout=subprocess.PIPE, stderr=sys.stderr)
    try:
        path = proc.stdout.readline().decode().strip()
        check(path.startswith("/dev/"), f"{mcu} with a plant process: pty path {path}")
        link = Link(path)
        check(link.hello() is not None, "HelloAck")
        link.pump_mcu(0.5)
        tl = [T(m[3]) for m in link.telemetry()]
        # Expected counts at MCU time t: plant counts minus those at power-up (-4, 7).
        errs = [abs(t["enc_p"] - (t["t_us"] // 1000) // 10) + abs(t["enc_y"] + (t["t_us"] // 1000) // 20) for t in tl]
        bad = [(t["t_us"], t["enc_p"], t["enc_y"]) for t, e in zip(tl, errs) if e > 2][:5]
        check(bool(tl) and max(errs) <= 2, f"encoders follow the plant from 0 at power-up (max error {max(errs) if errs else None} counts; first misses {bad})")
        f = [t for t in tl if t["status"] & 2]
        want = (24, -36, 48, 50, -25, 981, 200, -50, -400)
        got = f and tuple(f[-1][k] for k in ("gx", "gy", "gz", "ax", "ay", "az", "mx", "my", "mz"))
        check(bool(f) and got == want, f"IMU in rig axes through the UM7 packets: {got}")
        link.send("SetDuties", 0, 0, 0, 0)
        link.send("Arm", L.ARM_MAGIC)
        for _ in range(40):
            link.send("SetDuties", 5500, 6000, 5000, 7000)
            link.pump(0.005)
        rows = [line.split() for line in open(log)]
        check(any(r[1:] == ["5500", "6000", "5000", "7000"] for r in rows),
              f"the plant receives the measured duties: {rows[-1] if rows else None}")
        steps = [int(r[0]) for r in rows]
        check(steps[:3] == [0, 1000, 2000] and all(b - a == 1000 for a, b in zip(steps, steps[1:])),
              f"one STEP per simulated ms ({len(steps)} steps)")
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
        os.unlink(log)


if __name__ == "__main__":
    rc = main()
    if rc == 0:
        plant_channel(sys.argv[1] if len(sys.argv) > 1 else "atmega2560")
        if FAILS:
            print(f"plant channel: {len(FAILS)} check(s) failed", flush=True)
            rc = 1
        else:
            print("plant channel: all checks passed", flush=True)
    sys.exit(rc)
