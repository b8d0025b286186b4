#!/usr/bin/env python3
"""Crazyflie emulator for the bridge tests: one process, N Crazyflies, standard library only.

Written from the public Crazyflie documentation (the CRTP protocol pages of the firmware docs:
ports, the TOC / log / parameter protocol versions 2, the generic commander setpoint types,
the high-level commander packets, the localization and supervisor ports, and the firmware's
commander watchdog), not from any Crazyflie implementation. Each Crazyflie is the drone side of
CRTP over UDP as cflib's `udp://host:port` driver and CrazySim speak it: one datagram = one CRTP
packet, byte 0 the header (port << 4 | link bits | channel), then 0..30 payload bytes. Replies
go to the address that sent the last datagram.

CLI
  --cf HOST:PORT           one per Crazyflie (repeatable; port 0 = kernel-chosen)
  --start X,Y,Z,YAW_DEG    ENU start pose per Crazyflie (default i,0,0,0)
  --body-id N              NatNet rigid-body id per Crazyflie (default 1..N)
  --natnet-dest IP:PORT    stream every Crazyflie's true ENU pose as NatNet rigid bodies there
  --natnet-command-bind IP:PORT   --natnet-version 4.1   --up-axis y|z   --natnet-rate HZ (120)
  --battery-v V (4.1)      --drain-v-per-s R (0; while the motors run)
  --require-arming         motors only after an arming request (brushless Crazyflie); default:
                           auto-armed, as a Crazyflie 2.x
  --protocol-version N (12)   what platform / version answers (cflib switches on it)
  --control-port [IP:]P    fault injection, UDP JSON lines on 127.0.0.1 (0 = kernel-chosen)
  --status-period-s S (0.1)    --duration S

Protocol (what each port answers; payload layouts are little-endian)
  15 link control: ch 0 echo (cflib's latency ping), ch 1 source -> "Bitcraze Crazyflie" padded,
     ch 2 sink (dropped); the null packet 0xFF (port 15 ch 3, empty) -> a null packet (the udp
     driver's scan probe).
  13 platform: ch 1 [0] -> [0, protocol version]; [1] -> [1, firmware string]; [2] -> [2, type];
     ch 0 [1, arm] legacy arming request, [2] crash recovery, [0, cw], [3, n] accepted.
   9 supervisor (protocol >= 12): ch 0 [0x0C] -> [0x8C, info u16]; ch 1 [1, arm] -> [0x81, ok,
     armed], [2] -> [0x82, ok, recovered], [3] emergency stop, [4] emergency-stop watchdog.
   5 log: ch 0 TOC v1 (1 info, 0 item) and v2 (3 info -> [3, n u16, crc u32, 16 blocks, 128 ops];
     2 item [2, id u16] -> [2, id u16, type, group\\0name\\0]); ch 1 control: create/append v1/v2
     (0/1/6/7), delete 2, start 3 [3, id, period in 10 ms], stop 4, reset 5 -> [cmd, id, errno]
     (ENOENT, EEXIST, ENOMEM, E2BIG as the firmware); ch 2 data [id, ms u24, values] at the
     block's period, each value converted to its fetch type.
   2 param: ch 0 TOC v1/v2 as log (info v2 [3, n u16, crc u32]; type byte: 0x08 unsigned,
     0x04 float, low 2 bits size, 0x40 read-only); ch 1 read [id u16] -> [id u16, 0, value] or
     [id u16, ENOENT]; ch 2 write [id u16, value] -> [id u16, value] (read-only or wrong size:
     no answer, as the firmware); ch 3 misc [0, group\\0name\\0, type, value] set by name ->
     [0, group\\0name\\0, errno].
   4 mem: ch 0 [1] -> [1, 0] (no memories).
   7 generic commander ch 0: 0 stop, 7 position (x, y, z m, yaw deg), 8 / 1(legacy, yaw rate
     negated) velocity world (vx, vy, vz m/s, yaw rate deg/s), 10 / 5 hover (vx, vy body m/s,
     yaw rate deg/s, z m), 6 full state (pos mm, vel mm/s, acc mm/s^2 as i16, compressed quat
     u32, rates mrad/s i16); others counted unsupported. ch 1 [0, ms u32] notify-setpoint-stop
     hands control back to the high-level commander.
   3 legacy RPYT: thrust 0 = stop (cflib's close_link sends it); other thrusts unsupported.
   8 high-level commander ch 0: 0 group mask, 3 stop, 4 go_to [mask, rel, x,y,z, yaw rad, dur],
     12 go_to_2 [mask, rel, linear, ...], 7 takeoff_2 / 8 land_2 [mask, height, yaw, use
     current yaw, dur], 1 / 2 legacy takeoff / land [mask, height, dur]. A command applies when
     its mask is 0 or shares a bit with the group mask (default 0). Takeoff only from idle,
     go_to and land only while flying, as the firmware's planner. Paths: the 7th-order
     smoothstep (zero velocity, acceleration and jerk at both ends) or linear.
   6 localization: ch 0 extpos [x, y, z]; ch 1 generic [8, x,y,z, qx,qy,qz,qw] extpose,
     [3] emergency stop, [4] emergency-stop watchdog; ch 2 packed extpos [(id, x,y,z mm i16)*]
     for the item whose id is this Crazyflie's (its body id).
   0 console: "EMU: ..." lines on emergencies and watchdog events.
  Anything else is counted: garbage (empty or > 31 bytes), unknown port, malformed (a payload
  too short or of the wrong size for its command), unsupported.

Flight model
  A point mass with yaw, tracking the active reference with a PD law on the estimate (accel
  limited to 6 m/s^2, speed to 2.5 m/s). The estimate is the true pose plus an offset that each
  extpos / extpose resets (est = the mocap value), so extpos "moves" the drone: under a
  position hold a shifted extpos makes the true drone move the other way. The ground is z = 0.
  Motors off: the drone falls (g) and stays on the ground.
  Setpoint watchdog (firmware commander, COMMANDER_WDT_TIMEOUT_STABILIZE / _SHUTDOWN): with
  low-level setpoints, 0.5 s without a new one -> level out (attitude 0: horizontal velocity
  decays, vertical velocity 0); 2 s -> the null setpoint: motors off, the drone drops. The
  high-level commander streams its own setpoints, so it has no watchdog: a drone left in a
  high-level hover hovers on forever when the link is lost.
  Emergency stop (any of the three packets, or the watchdog packet not refreshed within 1 s
  once started): motors off and the supervisor locked (is_locked) until restart.
  Landing: when a land path ends the planner goes idle and the motors stop.
  Supervisor info bits: 0 can be armed, 1 armed, 2 auto armed, 3 can fly, 4 flying, 5 tumbled,
  6 locked, 7 crashed, 8 HL active, 9 HL trajectory finished, 10 HL disabled.
  Battery: vbat drains at --drain-v-per-s while the motors run; pm.state 3 (low power) below
  3.2 V; batteryLevel from a linear 3.0..4.2 V map. The firmware does not land on its own.

Output (stdout, one JSON object per line, flushed)
  {"event":"ready","t":0.0,"cfs":[{"addr":"127.0.0.1:p","body":1}],"control_port":P}
  every --status-period-s per Crazyflie: {"t","cf","mode","flying","pos","vel","yaw_deg","est",
    "vbat","armed","locked","counts":{...},"last":"position"}
  events: {"t","cf","event":NAME,...}

Control port (UDP JSON, one object per datagram; answered with {"ok":true|false,...}):
  {"op":"silence","cf":"127.0.0.1:p"} / {"op":"resume","cf":..}   stop / restart answering
  {"op":"battery","cf":..,"v":3.0}      {"op":"mocap","cf":..,"on":false[,"mode":"untracked"|"drop"]}
  {"op":"raw","cf":..,"hex":"5e01"}    send bytes as they are to the Crazyflie's client
  {"op":"status"} -> {"cfs":[status]}   {"op":"quit"}
"""

import argparse
import json
import math
import os
import select
import signal
import socket
import struct
import sys
import time
import zlib

G = 9.81
ACC_MAX = 6.0
SPEED_MAX = 2.5
KP, KD, KV = 16.0, 8.0, 8.0
WDT_LEVEL_S = 0.5
WDT_SHUTDOWN_S = 2.0
ESTOP_WDT_S = 1.0
LOW_POWER_V = 3.2
MAX_BLOCKS = 16
MAX_LOG_DATA = 26  # 30 - block id - 3-byte timestamp
ENOENT, E2BIG, ENOMEM, EEXIST, EINVAL = 2, 7, 12, 17, 22

PORT_CONSOLE, PORT_PARAM, PORT_COMMANDER, PORT_MEM, PORT_LOG = 0, 2, 3, 4, 5
PORT_LOC, PORT_GENERIC, PORT_HL, PORT_SUPERVISOR, PORT_PLATFORM, PORT_LINK = 6, 7, 8, 9, 13, 15

# Log types (id, struct code, size)
LOG_TYPES = {1: "B", 2: "H", 3: "I", 4: "b", 5: "h", 6: "i", 7: "f", 8: "e"}
# Param types: 0x08 unsigned, 0x04 float, low 2 bits size (0:1, 1:2, 2:4, 3:8)
PARAM_TYPES = {0x08: "B", 0x09: "H", 0x0A: "I", 0x0B: "Q", 0x00: "b", 0x01: "h", 0x02: "i",
               0x03: "q", 0x05: "e", 0x06: "f", 0x07: "d"}
PARAM_RO = 0x40

LOG_TOC = [
    ("stateEstimate", "x", 7), ("stateEstimate", "y", 7), ("stateEstimate", "z", 7),
    ("stateEstimate", "vx", 7), ("stateEstimate", "vy", 7), ("stateEstimate", "vz", 7),
    ("stateEstimate", "roll", 7), ("stateEstimate", "pitch", 7), ("stateEstimate", "yaw", 7),
    ("stateEstimate", "qx", 7), ("stateEstimate", "qy", 7), ("stateEstimate", "qz", 7),
    ("stateEstimate", "qw", 7),
    ("stateEstimateZ", "x", 5), ("stateEstimateZ", "y", 5), ("stateEstimateZ", "z", 5),
    ("stateEstimateZ", "vx", 5), ("stateEstimateZ", "vy", 5), ("stateEstimateZ", "vz", 5),
    ("stateEstimateZ", "quat", 3),
    ("stabilizer", "roll", 7), ("stabilizer", "pitch", 7), ("stabilizer", "yaw", 7),
    ("pm", "vbat", 7), ("pm", "batteryLevel", 1), ("pm", "state", 4),
    ("supervisor", "info", 2),
]

PARAMS = [
    # group, name, type, read-only, default
    ("stabilizer", "estimator", 0x08, False, 1),
    ("stabilizer", "controller", 0x08, False, 1),
    ("commander", "enHighLevel", 0x08, False, 1),
    ("kalman", "resetEstimation", 0x08, False, 0),
    ("locSrv", "extPosStdDev", 0x06, False, 0.01),
    ("locSrv", "extQuatStdDev", 0x06, False, 4.5e-3),
    ("supervisor", "tmblChckEn", 0x08, False, 1),
    ("motorPowerSet", "enable", 0x08, False, 0),
    ("hlCommander", "vtoff", 0x06, False, 0.5),
    ("firmware", "revision0", 0x0A, True, 0xC0F1E5),
    ("deck", "bcLighthouse4", 0x08, True, 0),
]


def now():
    return time.monotonic()


def emit(obj):
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


def toc_crc(entries):
    return zlib.crc32(json.dumps(entries).encode()) & 0xFFFFFFFF


LOG_CRC = toc_crc(LOG_TOC)
PARAM_CRC = toc_crc([p[:4] for p in PARAMS])


def smooth(tau):
    """7th-order smoothstep: zero velocity, acceleration and jerk at 0 and 1."""
    tau = min(1.0, max(0.0, tau))
    return tau ** 4 * (35 - 84 * tau + 70 * tau ** 2 - 20 * tau ** 3)


def smooth_d(tau):
    if tau <= 0.0 or tau >= 1.0:
        return 0.0
    return 140 * tau ** 3 * (1 - tau) ** 3


def decompress_quat(comp):
    """The firmware's quatcompress.h 'smallest three' format -> (x, y, z, w)."""
    i_largest = comp >> 30
    q = [0.0] * 4
    sum_sq = 0.0
    for i in range(3, -1, -1):
        if i != i_largest:
            mag = comp & 0x1FF
            neg = (comp >> 9) & 1
            comp >>= 10
            q[i] = (mag / 511.0) / math.sqrt(2.0) * (-1.0 if neg else 1.0)
            sum_sq += q[i] * q[i]
    q[i_largest] = math.sqrt(max(0.0, 1.0 - sum_sq))
    return q


def compress_quat(q):
    """(x, y, z, w) -> the firmware's 32-bit 'smallest three' format."""
    n = math.sqrt(sum(v * v for v in q)) or 1.0
    q = [v / n for v in q]
    i_largest = max(range(4), key=lambda i: abs(q[i]))
    negate = q[i_largest] < 0
    comp = i_largest
    for i in range(4):
        if i != i_largest:
            neg = (q[i] < 0) ^ negate
            mag = int(511 * (abs(q[i]) * math.sqrt(2.0)) + 0.5)
            comp = (comp << 10) | (int(neg) << 9) | min(mag, 511)
    return comp


def yaw_quat(yaw):
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


class Malformed(Exception):
    pass


def unpack(fmt, data):
    if struct.calcsize(fmt) != len(data):
        raise Malformed(f"{fmt} wants {struct.calcsize(fmt)} bytes, got {len(data)}")
    return struct.unpack(fmt, data)


class Planner:
    """The high-level commander's planner: idle, or following a path, then holding its end."""

    def __init__(self):
        self.state = "idle"  # idle | flying | landing
        self.start_p = self.end_p = (0.0, 0.0, 0.0)
        self.start_yaw = self.end_yaw = 0.0
        self.t0 = 0.0
        self.dur = 0.0
        self.linear = False

    def plan(self, t, p0, yaw0, p1, yaw1, dur, linear=False):
        self.start_p, self.end_p = tuple(p0), tuple(p1)
        self.start_yaw, self.end_yaw = yaw0, yaw0 + wrap(yaw1 - yaw0)
        self.t0, self.dur, self.linear = t, max(dur, 1e-3), linear

    def finished(self, t):
        return t - self.t0 >= self.dur

    def reference(self, t):
        tau = (t - self.t0) / self.dur
        if self.linear:
            s, ds = min(1.0, max(0.0, tau)), (1.0 if 0.0 <= tau < 1.0 else 0.0)
        else:
            s, ds = smooth(tau), smooth_d(tau)
        p = [a + (b - a) * s for a, b in zip(self.start_p, self.end_p)]
        v = [(b - a) * ds / self.dur for a, b in zip(self.start_p, self.end_p)]
        return p, v, self.start_yaw + (self.end_yaw - self.start_yaw) * s


class Crazyflie:
    def __init__(self, host, port, start, body_id, args, t0):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.setblocking(False)
        self.name = "%s:%d" % self.sock.getsockname()
        self.body_id = body_id
        self.t0 = t0
        self.args = args
        self.peer = None
        self.pos = [start[0], start[1], start[2]]
        self.vel = [0.0, 0.0, 0.0]
        self.yaw = math.radians(start[3])
        self.yaw_rate = 0.0
        self.offset = [0.0, 0.0, 0.0]  # estimate - truth
        self.yaw_offset = 0.0
        self.vbat = args.battery_v
        self.armed = not args.require_arming
        self.locked = False
        self.crashed = False
        self.motors = False
        self.mode = "idle"  # idle | low | hl | off
        self.low = None  # (kind, values, t)
        self.low_priority = False
        self.planner = Planner()
        self.group_mask = 0
        self.estop_wdt = None
        self.silenced = False
        self.mocap = True
        self.mocap_mode = "untracked"
        self.blocks = {}
        self.params = {f"{g}.{n}": v for g, n, _, _, v in PARAMS}
        self.counts = {k: 0 for k in ("rx", "tx", "garbage", "unknown_port", "malformed",
                                      "unsupported", "setpoint", "hl", "extpos", "param_write",
                                      "emergency", "log_data")}
        self.last = None
        self.events = []

    # ---------- helpers ----------
    def t(self):
        return now() - self.t0

    def event(self, name, **kw):
        self.events = (self.events + [name])[-64:]
        emit({"t": round(self.t(), 3), "cf": self.name, "event": name, **kw})

    def send(self, port, channel, payload):
        if self.silenced or self.peer is None:
            return
        header = (port << 4) | 0x0C | (channel & 3)
        try:
            self.sock.sendto(bytes([header]) + bytes(payload), self.peer)
            self.counts["tx"] += 1
        except OSError:
            pass

    def console(self, text):
        data = text.encode()
        for i in range(0, len(data), 30):
            self.send(PORT_CONSOLE, 0, data[i:i + 30])

    def est(self):
        return [self.pos[i] + self.offset[i] for i in range(3)]

    def est_yaw(self):
        return wrap(self.yaw + self.yaw_offset)

    def flying(self):
        return self.motors and self.pos[2] > 0.01

    def supervisor_info(self, t):
        hl_active = self.mode == "hl" and self.planner.state != "idle"
        bits = [
            not self.locked and not self.armed,  # can be armed
            self.armed,
            not self.args.require_arming,
            self.armed and not self.locked and not self.crashed,  # can fly
            self.flying(),
            False,  # tumbled
            self.locked,
            self.crashed,
            hl_active,
            hl_active and self.planner.finished(t),
            self.params["commander.enHighLevel"] == 0,
        ]
        return sum(1 << i for i, b in enumerate(bits) if b)

    def can_fly(self):
        return self.armed and not self.locked and not self.crashed

    # ---------- receive ----------
    def receive(self):
        while True:
            try:
                data, addr = self.sock.recvfrom(2048)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            if self.silenced:
                continue
            self.counts["rx"] += 1
            if len(data) == 0 or len(data) > 31:
                self.counts["garbage"] += 1
                continue
            self.peer = addr
            port, channel, payload = data[0] >> 4, data[0] & 3, data[1:]
            handler = self.handlers().get(port)
            if handler is None:
                self.counts["unknown_port"] += 1
                continue
            try:
                handler(channel, payload)
            except (Malformed, IndexError, struct.error, ValueError, UnicodeDecodeError) as e:
                self.counts["malformed"] += 1
                if self.args.verbose:
                    self.event("malformed", port=port, channel=channel, error=str(e))

    def handlers(self):
        return {PORT_LINK: self.on_link, PORT_PLATFORM: self.on_platform,
                PORT_SUPERVISOR: self.on_supervisor, PORT_LOG: self.on_log,
                PORT_PARAM: self.on_param, PORT_MEM: self.on_mem,
                PORT_GENERIC: self.on_generic, PORT_COMMANDER: self.on_rpyt,
                PORT_HL: self.on_hl, PORT_LOC: self.on_loc, PORT_CONSOLE: lambda c, p: None}

    def on_link(self, ch, p):
        if ch == 0:
            self.send(PORT_LINK, 0, p)
        elif ch == 1:
            self.send(PORT_LINK, 1, b"Bitcraze Crazyflie".ljust(30, b"\0"))
        elif ch == 3 and len(p) == 0:
            self.send(PORT_LINK, 3, b"")

    def on_platform(self, ch, p):
        if ch == 1:
            if p[0] == 0:
                self.send(PORT_PLATFORM, 1, bytes([0, self.args.protocol_version]))
            elif p[0] == 1:
                self.send(PORT_PLATFORM, 1, b"\x01" + b"2025.02 emulator")
            elif p[0] == 2:
                self.send(PORT_PLATFORM, 1, b"\x02" + b"CF21")
            else:
                self.counts["unsupported"] += 1
        elif ch == 0:
            if p[0] == 1:
                self.request_arming(bool(unpack("<BB", p)[1]))
            elif p[0] == 2:
                self.recover()
            elif p[0] not in (0, 3):
                self.counts["unsupported"] += 1

    def request_arming(self, arm):
        ok = not self.locked and not self.flying()
        if ok:
            self.armed = arm or not self.args.require_arming
            self.event("arming", armed=self.armed)
        return ok

    def recover(self):
        ok = self.crashed and not self.locked
        if ok:
            self.crashed = False
        return ok

    def on_supervisor(self, ch, p):
        if ch == 0 and p[0] == 0x0C:
            self.send(PORT_SUPERVISOR, 0, struct.pack("<BH", 0x8C, self.supervisor_info(self.t())))
        elif ch == 1 and p[0] == 1:
            ok = self.request_arming(bool(unpack("<BB", p)[1]))
            self.send(PORT_SUPERVISOR, 1, bytes([0x81, int(ok), int(self.armed)]))
        elif ch == 1 and p[0] == 2:
            ok = self.recover()
            self.send(PORT_SUPERVISOR, 1, bytes([0x82, int(ok), int(not self.crashed)]))
        elif ch == 1 and p[0] == 3:
            self.emergency_stop("supervisor")
        elif ch == 1 and p[0] == 4:
            self.estop_wdt = self.t()
        else:
            self.counts["unsupported"] += 1

    # ---------- TOCs ----------
    def toc(self, port, p, items, crc, info_tail):
        cmd = p[0]
        n = len(items)
        if cmd == 3:  # info v2
            self.send(port, 0, struct.pack("<BHI", 3, n, crc) + info_tail)
        elif cmd == 1:  # info v1
            self.send(port, 0, struct.pack("<BBI", 1, min(n, 255), crc) + info_tail)
        elif cmd == 2:
            (_, ident) = unpack("<BH", p)
            if ident < n:
                self.send(port, 0, struct.pack("<BH", 2, ident) + items[ident])
        elif cmd == 0:
            (_, ident) = unpack("<BB", p)
            if ident < n:
                self.send(port, 0, struct.pack("<BB", 0, ident) + items[ident])
        else:
            self.counts["unsupported"] += 1

    @staticmethod
    def toc_item(group, name, type_byte):
        return bytes([type_byte]) + group.encode() + b"\0" + name.encode() + b"\0"

    # ---------- log ----------
    def on_log(self, ch, p):
        if ch == 0:
            items = [self.toc_item(g, n, ty) for g, n, ty in LOG_TOC]
            self.toc(PORT_LOG, p, items, LOG_CRC, bytes([MAX_BLOCKS, 128]))
        elif ch == 1:
            self.log_control(p)
        else:
            self.counts["unsupported"] += 1

    def log_control(self, p):
        cmd = p[0]
        if cmd == 5:
            self.blocks.clear()
            self.send(PORT_LOG, 1, bytes([5, 0, 0]))
            return
        block_id = p[1]
        if cmd in (0, 6, 1, 7):
            err = self.log_add(cmd, block_id, p[2:])
        elif cmd == 2:
            err = 0 if self.blocks.pop(block_id, None) is not None else ENOENT
        elif cmd == 3:
            (_, _, period) = unpack("<BBB", p)
            b = self.blocks.get(block_id)
            err = ENOENT if b is None else (EINVAL if period == 0 else 0)
            if err == 0:
                b["period"] = period * 0.01
                b["next"] = self.t()
                b["started"] = True
        elif cmd == 4:
            b = self.blocks.get(block_id)
            err = ENOENT if b is None else 0
            if b is not None:
                b["started"] = False
        else:
            self.counts["unsupported"] += 1
            return
        self.send(PORT_LOG, 1, bytes([cmd, block_id, err]))

    def log_add(self, cmd, block_id, ops):
        v2 = cmd in (6, 7)
        step = 3 if v2 else 2
        if len(ops) % step != 0:
            raise Malformed("log block ops")
        if cmd in (0, 6):
            if block_id in self.blocks:
                return EEXIST
            if len(self.blocks) >= MAX_BLOCKS:
                return ENOMEM
            block = {"vars": [], "started": False, "period": 0.1, "next": 0.0}
        else:
            block = self.blocks.get(block_id)
            if block is None:
                return ENOENT
        new = list(block["vars"])
        for i in range(0, len(ops), step):
            types = ops[i]
            ident = struct.unpack("<H", ops[i + 1:i + 3])[0] if v2 else ops[i + 1]
            fetch, stored = types & 0x0F, types >> 4
            if ident >= len(LOG_TOC) or fetch not in LOG_TYPES:
                return ENOENT
            del stored  # the firmware uses its own stored type; so does the emulator
            new.append((ident, fetch))
        if sum(struct.calcsize(LOG_TYPES[f]) for _, f in new) > MAX_LOG_DATA:
            return E2BIG
        block["vars"] = new
        self.blocks[block_id] = block
        return 0

    def log_value(self, ident, t):
        g, n, _ = LOG_TOC[ident]
        e = self.est()
        yaw = self.est_yaw()
        if g == "stateEstimate":
            q = yaw_quat(yaw)
            return {"x": e[0], "y": e[1], "z": e[2], "vx": self.vel[0], "vy": self.vel[1],
                    "vz": self.vel[2], "roll": 0.0, "pitch": 0.0, "yaw": math.degrees(yaw),
                    "qx": q[0], "qy": q[1], "qz": q[2], "qw": q[3]}[n]
        if g == "stateEstimateZ":
            if n == "quat":
                return compress_quat(yaw_quat(yaw))
            vals = {"x": e[0], "y": e[1], "z": e[2], "vx": self.vel[0], "vy": self.vel[1],
                    "vz": self.vel[2]}
            return vals[n] * 1000.0
        if g == "stabilizer":
            return {"roll": 0.0, "pitch": 0.0, "yaw": math.degrees(yaw)}[n]
        if g == "pm":
            level = max(0.0, min(100.0, (self.vbat - 3.0) / 1.2 * 100.0))
            return {"vbat": self.vbat, "batteryLevel": level,
                    "state": 3 if self.vbat < LOW_POWER_V else 0}[n]
        return self.supervisor_info(t)

    @staticmethod
    def convert(value, fetch):
        code = LOG_TYPES[fetch]
        if code in "fe":
            return struct.pack("<" + code, float(value))
        bits = struct.calcsize(code) * 8
        v = int(round(value))
        if code.isupper():
            v = max(0, min(v, (1 << bits) - 1))
        else:
            v = max(-(1 << (bits - 1)), min(v, (1 << (bits - 1)) - 1))
        return struct.pack("<" + code, v)

    def stream_logs(self, t):
        for block_id, b in self.blocks.items():
            if not b["started"] or t < b["next"]:
                continue
            b["next"] = max(b["next"] + b["period"], t - b["period"])
            ms = int(t * 1000) & 0xFFFFFF
            data = bytes([block_id]) + struct.pack("<I", ms)[:3]
            for ident, fetch in b["vars"]:
                data += self.convert(self.log_value(ident, t), fetch)
            self.send(PORT_LOG, 2, data)
            self.counts["log_data"] += 1

    # ---------- params ----------
    def on_param(self, ch, p):
        if ch == 0:
            items = [self.toc_item(g, n, ty | (PARAM_RO if ro else 0)) for g, n, ty, ro, _ in PARAMS]
            self.toc(PORT_PARAM, p, items, PARAM_CRC, b"")
        elif ch == 1:
            (ident,) = unpack("<H", p)
            if ident >= len(PARAMS):
                self.send(PORT_PARAM, 1, struct.pack("<HB", ident, ENOENT))
            else:
                self.send(PORT_PARAM, 1, struct.pack("<HB", ident, 0) + self.param_bytes(ident))
        elif ch == 2:
            (ident,) = struct.unpack("<H", p[:2])
            if ident >= len(PARAMS):
                return
            g, n, ty, ro, _ = PARAMS[ident]
            code = PARAM_TYPES[ty]
            if ro or len(p) - 2 != struct.calcsize(code):
                self.counts["malformed" if not ro else "unsupported"] += 1
                return
            self.set_param(f"{g}.{n}", struct.unpack("<" + code, p[2:])[0])
            self.send(PORT_PARAM, 2, struct.pack("<H", ident) + self.param_bytes(ident))
        elif ch == 3 and p[0] == 0:
            self.param_set_by_name(p)
        else:
            self.counts["unsupported"] += 1

    def param_bytes(self, ident):
        g, n, ty, _, _ = PARAMS[ident]
        v = self.params[f"{g}.{n}"]
        return struct.pack("<" + PARAM_TYPES[ty], v)

    def param_set_by_name(self, p):
        parts = p[1:].split(b"\0", 2)
        if len(parts) < 3:
            raise Malformed("set by name")
        full = parts[0].decode() + "." + parts[1].decode()
        rest = parts[2]
        names = [f"{g}.{n}" for g, n, _, _, _ in PARAMS]
        head = p[:len(p) - len(rest)]
        if full not in names:
            self.send(PORT_PARAM, 3, head + bytes([ENOENT]))
            return
        g, n, ty, ro, _ = PARAMS[names.index(full)]
        code = PARAM_TYPES[ty]
        if ro or len(rest) != 1 + struct.calcsize(code) or rest[0] != ty:
            self.send(PORT_PARAM, 3, head + bytes([EINVAL]))
            return
        self.set_param(full, struct.unpack("<" + code, rest[1:])[0])
        self.send(PORT_PARAM, 3, head + bytes([0]))

    def set_param(self, full, value):
        self.counts["param_write"] += 1
        self.params[full] = value
        self.event("param", param=full, value=value)
        if full == "kalman.resetEstimation" and value:
            self.offset = [0.0, 0.0, 0.0]
            self.yaw_offset = 0.0
            self.params[full] = 0

    def on_mem(self, ch, p):
        if ch == 0 and p[0] == 1:
            self.send(PORT_MEM, 0, bytes([1, 0]))
        else:
            self.counts["unsupported"] += 1

    # ---------- setpoints ----------
    def low_setpoint(self, kind, values):
        self.counts["setpoint"] += 1
        self.last = kind
        t = self.t()
        if self.locked:
            return
        if kind == "stop":
            self.motors_off("stop setpoint")
            self.low = None
            self.low_priority = True
            return
        if not self.can_fly():
            return
        if self.mode == "hl":
            self.planner.state = "idle"
        self.low_priority = True
        self.low = (kind, values, t)
        self.mode = "low"
        self.motors = True

    def on_generic(self, ch, p):
        if ch == 1:
            if p[0] == 0:
                unpack("<BI", p)
                self.low_priority = False
                self.low = None
                if self.mode == "low":
                    # hand over: the planner holds where the drone is
                    self.start_hold()
                self.event("notify_setpoint_stop")
            else:
                self.counts["unsupported"] += 1
            return
        if ch != 0:
            self.counts["unsupported"] += 1
            return
        kind = p[0]
        if kind == 0:
            unpack("<B", p)
            self.low_setpoint("stop", ())
        elif kind == 7:
            self.low_setpoint("position", unpack("<Bffff", p)[1:])
        elif kind in (8, 1):
            vx, vy, vz, yr = unpack("<Bffff", p)[1:]
            self.low_setpoint("velocity", (vx, vy, vz, yr if kind == 8 else -yr))
        elif kind in (10, 5):
            self.low_setpoint("hover", unpack("<Bffff", p)[1:])
        elif kind == 6:
            v = unpack("<BhhhhhhhhhIhhh", p)[1:]
            pos = [x / 1000.0 for x in v[0:3]]
            vel = [x / 1000.0 for x in v[3:6]]
            q = decompress_quat(v[9])
            yaw = math.atan2(2 * (q[3] * q[2] + q[0] * q[1]), 1 - 2 * (q[1] ** 2 + q[2] ** 2))
            self.low_setpoint("full_state", (pos, vel, yaw))
        else:
            self.counts["unsupported"] += 1

    def on_rpyt(self, ch, p):
        _, _, _, thrust = unpack("<fffH", p)
        if thrust == 0:
            self.low_setpoint("stop", ())
        else:
            self.counts["unsupported"] += 1

    def start_hold(self):
        t = self.t()
        e = self.est()
        self.mode = "hl"
        self.planner.state = "flying" if self.motors else "idle"
        self.planner.plan(t, e, self.est_yaw(), e, self.est_yaw(), 1e-3)

    # ---------- high-level commander ----------
    def on_hl(self, ch, p):
        if ch != 0:
            self.counts["unsupported"] += 1
            return
        cmd = p[0]
        self.counts["hl"] += 1
        if cmd == 0:
            self.group_mask = unpack("<BB", p)[1]
            return
        mask = p[1]
        if mask != 0 and (mask & self.group_mask) == 0:
            return
        t = self.t()
        if cmd == 3:
            unpack("<BB", p)
            self.last = "hl_stop"
            self.planner.state = "idle"
            self.motors_off("hl stop")
        elif cmd in (7, 1):
            if cmd == 7:
                _, _, height, yaw, use_current, dur = unpack("<BBff?f", p)
            else:
                _, _, height, dur = unpack("<BBff", p)
                yaw, use_current = 0.0, True
            self.hl_takeoff(t, height, self.est_yaw() if use_current else yaw, dur)
        elif cmd in (8, 2):
            if cmd == 8:
                _, _, height, yaw, use_current, dur = unpack("<BBff?f", p)
            else:
                _, _, height, dur = unpack("<BBff", p)
                yaw, use_current = 0.0, True
            self.hl_path(t, "land", None, height, self.est_yaw() if use_current else yaw, dur)
        elif cmd in (4, 12):
            if cmd == 4:
                _, _, rel, x, y, z, yaw, dur = unpack("<BBBfffff", p)
                linear = False
            else:
                _, _, rel, linear, x, y, z, yaw, dur = unpack("<BBBBfffff", p)
            self.hl_path(t, "go_to", (x, y, z), None, yaw, dur, bool(rel), bool(linear))
        else:
            self.counts["unsupported"] += 1

    def hl_ready(self, what):
        if self.params["commander.enHighLevel"] == 0 or not self.can_fly():
            self.event("hl_rejected", command=what, reason="cannot fly")
            return False
        if self.low_priority and self.low is not None:
            self.event("hl_rejected", command=what, reason="low-level setpoints have priority")
            return False
        return True

    def hl_takeoff(self, t, height, yaw, dur):
        if not self.hl_ready("takeoff") or (self.mode == "hl" and self.planner.state != "idle"):
            return
        e = self.est()
        self.last = "takeoff"
        self.mode = "hl"
        self.motors = True
        self.planner.state = "flying"
        self.planner.plan(t, e, self.est_yaw(), (e[0], e[1], height), yaw, dur)
        self.event("takeoff", height=height)

    def hl_path(self, t, what, target, height, yaw, dur, relative=False, linear=False):
        if not self.hl_ready(what) or self.mode != "hl" or self.planner.state == "idle":
            self.event("hl_rejected", command=what, reason="not flying")
            return
        ref, _, _ = self.planner.reference(t)
        if what == "land":
            end = (ref[0], ref[1], height)
            self.planner.state = "landing"
        else:
            end = tuple(ref[i] + target[i] for i in range(3)) if relative else target
            yaw = self.planner.end_yaw + yaw if relative else yaw
        self.last = what
        self.planner.plan(t, ref, self.est_yaw(), end, yaw, dur, linear)
        self.event(what, target=[round(v, 3) for v in end])

    # ---------- localization ----------
    def on_loc(self, ch, p):
        if ch == 0:
            self.extpos(unpack("<fff", p), None)
        elif ch == 1:
            kind = p[0]
            if kind == 8:
                v = unpack("<Bfffffff", p)[1:]
                self.extpos(v[0:3], v[3:7])
            elif kind == 3:
                self.emergency_stop("localization")
            elif kind == 4:
                self.estop_wdt = self.t()
            elif kind == 9:
                self.packed(p[1:], True)
            else:
                self.counts["unsupported"] += 1
        elif ch == 2:
            self.packed(p, False)
        else:
            self.counts["unsupported"] += 1

    def packed(self, p, with_quat):
        size = 11 if with_quat else 7
        if len(p) == 0 or len(p) % size:
            raise Malformed("packed extpos")
        for i in range(0, len(p), size):
            item = p[i:i + size]
            if item[0] == self.body_id:
                x, y, z = struct.unpack("<hhh", item[1:7])
                quat = decompress_quat(struct.unpack("<I", item[7:11])[0]) if with_quat else None
                self.extpos((x / 1000.0, y / 1000.0, z / 1000.0), quat)

    def extpos(self, pos, quat):
        if not all(math.isfinite(v) for v in pos):
            raise Malformed("non-finite extpos")
        self.counts["extpos"] += 1
        self.offset = [pos[i] - self.pos[i] for i in range(3)]
        if quat is not None:
            qx, qy, qz, qw = quat
            yaw = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
            self.yaw_offset = wrap(yaw - self.yaw)

    def emergency_stop(self, why):
        self.counts["emergency"] += 1
        self.last = "emergency"
        self.locked = True
        self.planner.state = "idle"
        self.motors_off("emergency stop (%s)" % why)
        self.console("EMU: emergency stop, locked\n")

    def motors_off(self, why):
        if self.motors:
            self.event("motors_off", reason=why)
        self.motors = False
        self.mode = "off" if self.pos[2] > 0.01 else "idle"
        self.low = None

    # ---------- physics ----------
    def reference(self, t):
        """(pos_ref | None, vel_ref, yaw target | None, yaw rate) for the active controller."""
        if self.mode == "hl" and self.planner.state != "idle":
            p, v, yaw = self.planner.reference(t)
            if self.planner.state == "landing" and self.planner.finished(t):
                self.planner.state = "idle"
                self.motors_off("landed")
                self.event("landed")
                return None
            return p, v, yaw, 0.0
        if self.mode != "low" or self.low is None:
            return None
        kind, vals, ts = self.low
        age = t - ts
        if age > WDT_SHUTDOWN_S:
            self.event("watchdog_shutdown")
            self.console("EMU: commander watchdog, motors off\n")
            self.motors_off("setpoint watchdog")
            self.low_priority = False
            return None
        if age > WDT_LEVEL_S:
            if self.last != "level":
                self.event("watchdog_level")
                self.last = "level"
            return "level"
        if kind == "position":
            x, y, z, yaw = vals
            return (x, y, z), (0.0, 0.0, 0.0), math.radians(yaw), 0.0
        if kind == "velocity":
            vx, vy, vz, yr = vals
            return None, (vx, vy, vz), None, math.radians(yr)
        if kind == "hover":
            vx, vy, yr, z = vals
            c, s = math.cos(self.est_yaw()), math.sin(self.est_yaw())
            return ("z", z), (vx * c - vy * s, vx * s + vy * c, 0.0), None, math.radians(yr)
        if kind == "full_state":
            pos, vel, yaw = vals
            return pos, vel, yaw, 0.0
        return None

    def step(self, dt, t):
        if self.estop_wdt is not None and t - self.estop_wdt > ESTOP_WDT_S and not self.locked:
            self.emergency_stop("watchdog")
        if self.motors:
            self.vbat = max(0.0, self.vbat - self.args.drain_v_per_s * dt)
        ref = self.reference(t) if self.motors else None
        acc = [0.0, 0.0, 0.0]
        yaw_rate = 0.0
        if not self.motors:
            acc = [0.0, 0.0, -G if self.pos[2] > 0.0 else 0.0]
        elif ref == "level":
            acc = [-self.vel[0] / 2.0, -self.vel[1] / 2.0, -KV * self.vel[2]]
        elif ref is not None:
            acc, yaw_rate = self.control(ref)
        else:
            acc = [-KV * v for v in self.vel]
        n = math.sqrt(sum(a * a for a in acc))
        if self.motors and n > ACC_MAX:
            acc = [a * ACC_MAX / n for a in acc]
        for i in range(3):
            self.vel[i] += acc[i] * dt
        s = math.sqrt(sum(v * v for v in self.vel))
        if self.motors and s > SPEED_MAX:
            self.vel = [v * SPEED_MAX / s for v in self.vel]
        for i in range(3):
            self.pos[i] += self.vel[i] * dt
        if self.pos[2] <= 0.0:
            self.pos[2] = 0.0
            self.vel[2] = max(0.0, self.vel[2])
            if not self.motors:
                self.vel = [0.0, 0.0, 0.0]
                if self.mode == "off":
                    self.mode = "idle"
        self.yaw_rate = yaw_rate
        self.yaw = wrap(self.yaw + yaw_rate * dt)

    def control(self, ref):
        pos_ref, vel_ref, yaw_ref, yaw_rate = ref
        e = self.est()
        acc = [KV * (vel_ref[i] - self.vel[i]) for i in range(3)]
        if isinstance(pos_ref, tuple) and len(pos_ref) == 2 and pos_ref[0] == "z":
            acc[2] = KP * (pos_ref[1] - e[2]) + KD * (0.0 - self.vel[2])
        elif pos_ref is not None:
            acc = [KP * (pos_ref[i] - e[i]) + KD * (vel_ref[i] - self.vel[i]) for i in range(3)]
        if yaw_ref is not None:
            yaw_rate = wrap(yaw_ref - self.est_yaw()) / 0.2
        return acc, yaw_rate

    def body(self):
        h = self.yaw / 2.0
        return (self.body_id, tuple(self.pos), (math.cos(h), 0.0, 0.0, math.sin(h)), self.mocap)

    def status(self):
        r = lambda v: [round(x, 4) for x in v]
        return {"t": round(self.t(), 3), "cf": self.name, "body": self.body_id, "mode": self.mode,
                "planner": self.planner.state, "flying": self.flying(), "motors": self.motors,
                "pos": r(self.pos), "vel": r(self.vel), "yaw_deg": round(math.degrees(self.yaw), 2),
                "est": r(self.est()), "vbat": round(self.vbat, 3), "armed": self.armed,
                "locked": self.locked, "silenced": self.silenced, "mocap": self.mocap,
                "params": {k: v for k, v in self.params.items()}, "last": self.last,
                "blocks": len(self.blocks), "counts": dict(self.counts), "events": self.events}


def parse_addr(text, default_port, what):
    host, _, port = text.rpartition(":")
    if not host:
        host, port = text, str(default_port)
    try:
        return host, int(port)
    except ValueError:
        raise SystemExit(f"{what} {text!r}: not HOST:PORT")


def control_ops(sock, by_name, cfs):
    quit_now = False
    while True:
        try:
            data, addr = sock.recvfrom(65536)
        except (BlockingIOError, InterruptedError, OSError):
            return quit_now
        out = {"ok": True}
        try:
            msg = json.loads(data.decode("utf-8"))
            op = msg["op"]
            out["op"] = op
            if op == "quit":
                quit_now = True
            elif op == "status":
                out["cfs"] = [cf.status() for cf in cfs]
            else:
                cf = by_name.get(msg.get("cf"))
                if cf is None:
                    raise KeyError(f"no Crazyflie {msg.get('cf')!r}")
                if op in ("silence", "resume"):
                    cf.silenced = op == "silence"
                    cf.event(op)
                elif op == "raw":
                    if cf.peer is not None:
                        cf.sock.sendto(bytes.fromhex(msg["hex"]), cf.peer)
                elif op == "battery":
                    cf.vbat = float(msg["v"])
                    cf.event("battery", v=cf.vbat)
                elif op == "mocap":
                    cf.mocap = bool(msg["on"])
                    cf.mocap_mode = msg.get("mode", "untracked")
                    if cf.mocap_mode not in ("untracked", "drop"):
                        raise ValueError(f"mode {cf.mocap_mode!r}")
                    cf.event("mocap", on=cf.mocap, mode=cf.mocap_mode)
                else:
                    raise KeyError(f"unknown op {op!r}")
        except (ValueError, KeyError, TypeError, UnicodeDecodeError) as e:
            out = {"ok": False, "error": str(e)}
        try:
            sock.sendto(json.dumps(out).encode("utf-8"), addr)
        except OSError:
            pass


def make_natnet(args):
    here = os.path.dirname(os.path.abspath(__file__))
    sys.path.insert(0, os.path.normpath(os.path.join(here, "../../../mocap/tests/peers")))
    from natnet_emulator import NatNetServer

    version = tuple(int(v) for v in args.natnet_version.split("."))
    cmd = parse_addr(args.natnet_command_bind, 1510, "--natnet-command-bind") \
        if args.natnet_command_bind else None
    data_ip = cmd[0] if cmd is not None else "127.0.0.1"
    return NatNetServer(data_dest=parse_addr(args.natnet_dest, 1511, "--natnet-dest"),
                        command_bind=cmd, version=version, up_axis=args.up_axis,
                        data_bind=(data_ip, 0))


def parse_args():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cf", action="append", required=True)
    p.add_argument("--start", action="append", default=[])
    p.add_argument("--body-id", type=int, action="append", default=[])
    p.add_argument("--natnet-dest")
    p.add_argument("--natnet-command-bind")
    p.add_argument("--natnet-version", default="4.1")
    p.add_argument("--natnet-rate", type=float, default=120.0)
    p.add_argument("--up-axis", choices=["y", "z"], default="y")
    p.add_argument("--battery-v", type=float, default=4.1)
    p.add_argument("--drain-v-per-s", type=float, default=0.0)
    p.add_argument("--require-arming", action="store_true")
    p.add_argument("--protocol-version", type=int, default=12)
    p.add_argument("--control-port")
    p.add_argument("--status-period-s", type=float, default=0.1)
    p.add_argument("--duration", type=float)
    p.add_argument("--verbose", action="store_true")
    argv = []
    it = iter(sys.argv[1:])
    for a in it:  # `--start -1,2,0,90` would look like an option to argparse
        argv.append("--start=" + next(it, "") if a == "--start" else a)
    args = p.parse_args(argv)
    n = len(args.cf)
    for name, given in (("--start", args.start), ("--body-id", args.body_id)):
        if given and len(given) != n:
            raise SystemExit(f"{name} given {len(given)} times for {n} Crazyflies")
    return args


def main():
    args = parse_args()
    n = len(args.cf)
    starts = []
    for i in range(n):
        if not args.start:
            starts.append([float(i), 0.0, 0.0, 0.0])
            continue
        try:
            vals = [float(v) for v in args.start[i].split(",")]
        except ValueError:
            raise SystemExit(f"--start {args.start[i]!r}: not numbers")
        if len(vals) != 4:
            raise SystemExit(f"--start {args.start[i]!r}: want X,Y,Z,YAW_DEG")
        starts.append(vals)
    body_ids = args.body_id or list(range(1, n + 1))
    t0 = now()
    cfs = []
    for i, spec in enumerate(args.cf):
        host, port = parse_addr(spec, 19850, "--cf")
        try:
            cfs.append(Crazyflie(host, port, starts[i], body_ids[i], args, t0))
        except OSError as e:
            raise SystemExit(f"--cf {spec}: cannot bind: {e}")
    by_name = {cf.name: cf for cf in cfs}
    natnet = make_natnet(args) if args.natnet_dest else None
    control = None
    if args.control_port is not None:
        cip, cport = parse_addr(args.control_port, 0, "--control-port") if ":" in args.control_port \
            else ("127.0.0.1", int(args.control_port))
        control = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        control.bind((cip, cport))
        control.setblocking(False)
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    emit({"event": "ready", "t": 0.0, "cfs": [{"addr": cf.name, "body": cf.body_id} for cf in cfs],
          "control_port": control.getsockname()[1] if control else None,
          "natnet": args.natnet_dest})
    run(args, cfs, by_name, natnet, control, stop, t0)
    emit({"event": "exit", "t": round(now() - t0, 3)})


def run(args, cfs, by_name, natnet, control, stop, t0):
    natnet_period = 1.0 / args.natnet_rate if args.natnet_rate > 0 else None
    next_natnet = next_status = last_step = now()
    step_period = 0.005
    socks = [cf.sock for cf in cfs] + ([control] if control else [])
    by_sock = {cf.sock: cf for cf in cfs}
    while not stop:
        t = now()
        if args.duration is not None and t - t0 >= args.duration:
            break
        deadline = min(last_step + step_period, next_status, next_natnet if natnet else t + 1.0)
        try:
            ready, _, _ = select.select(socks, [], [], max(0.0, deadline - t))
        except InterruptedError:
            ready = []
        for s in ready:
            if s is control:
                if control_ops(control, by_name, cfs):
                    stop.append(1)
            else:
                by_sock[s].receive()
        t = now()
        if t - last_step >= step_period:
            dt = min(t - last_step, 0.1)
            for cf in cfs:
                cf.step(dt, t - t0)
            last_step = t
        for cf in cfs:
            cf.stream_logs(t - t0)
        if natnet is not None and t >= next_natnet:
            bodies = [cf.body() for cf in cfs if cf.mocap or cf.mocap_mode == "untracked"]
            try:
                natnet.send_frame(bodies)
            except OSError:
                pass
            next_natnet = max(next_natnet + natnet_period, t - natnet_period)
        if t >= next_status and args.status_period_s > 0:
            for cf in cfs:
                emit(cf.status())
            next_status = max(next_status + args.status_period_s, t)


if __name__ == "__main__":
    main()
