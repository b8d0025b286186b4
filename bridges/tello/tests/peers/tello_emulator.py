#!/usr/bin/env python3
"""Tello EDU emulator for the bridge tests: one process, N Tellos, standard library only.

Written from the public Tello SDK 2.0 / 3.0 user guides, not from any Tello
implementation.

CLI
  --tello IP[:PORT]        one per Tello (repeatable); each binds its own address; port 8889
  --state-port P           the state string goes to <address that sent `command`>:P (8890)
  --start X,Y,Z,YAW_DEG    ENU start pose (m, deg counter-clockwise from east), one per Tello
  --natnet-dest IP:PORT    stream every Tello's ENU pose as NatNet rigid bodies there
  --natnet-command-bind IP:PORT   the NatNet server's command socket (NAT_CONNECT replies);
                           frames are sent from this IP too (else from 127.0.0.1)
  --natnet-version 4.1     --up-axis y|z     --natnet-rate HZ (120)
  --body-id N              rigid-body id per Tello (repeatable; default 0..N-1)
  --battery PCT (87)       --battery-drain-pct-per-s R (0; drained while the motors run)
  --duration S             exit after S seconds (default: run until `quit` or SIGTERM)
  --control-port [IP:]P    fault injection, UDP JSON lines on 127.0.0.1 (0 = kernel-chosen)
  --autoland-s S (15)      --status-period-s S (0.1)

Protocol behaviour
  * Before `command` every datagram is ignored (no reply): the guide only says `command` must
    come first and defines no answer for anything else, and a Tello outside SDK mode does not
    parse the text protocol. `command` always answers `ok` (also when repeated) and points the
    state string at the sender's IP.
  * Trailing NULs, CR and LF are stripped (the original CoFlyers bridge sends `command\\0` and a
    NUL-padded 64-byte `rc %f ...`). Anything that is not ASCII, unknown or malformed gets
    `error` (a counted `garbage` / `error`).
  * Replies go to the sender's (IP, port). State string (SDK 2.0 form, 10 Hz, from the Tello's
    command socket, to <command sender IP>:state-port):
      mid:-2;x:-200;y:-200;z:-200;mpry:0,0,0;pitch:P;roll:R;yaw:Y;vgx:..;vgy:..;vgz:..;
      templ:60;temph:63;tof:T;h:H;bat:B;baro:M.MM;time:S;agx:..;agy:..;agz:..;\\r\\n
    pitch/roll/yaw in integer degrees in the Tello's own frame: yaw is clockwise from the heading
    at start-up (so ENU yaw = start yaw - Tello yaw); pitch is positive nose up, roll positive
    right wing down. vgx/vgy/vgz in integer dm/s in the start-up heading frame (x forward, y
    right, z down). h = height above the start point in cm; tof = h + 10 cm (the sensor sits
    above the floor), baro in m (100 m + ENU z), time = motor-on seconds, ag* in 0.001 g.
  * `takeoff` climbs to 0.8 m above the start point at 1 m/s and answers `ok` once there
    (`ok` at once if already flying). `land` descends at 1 m/s and answers `ok` on touch-down
    (`ok` at once if already on the ground). Every sender of a repeated `takeoff` / `land`
    during the manoeuvre is answered when it ends. `emergency` stops the motors at once (drops
    to the ground), answers `ok`, and every `rc` is ignored until the next `takeoff`.
  * `rc a b c d` (no reply; decimals accepted, each must lie in -100..100, else `error`): the
    stick values persist until the next `rc`, like a held stick. Target velocity in the body
    frame: forward = b/100 * 1.0 m/s, right = a/100 * 1.0 m/s, up = c/100 * 1.0 m/s, yaw rate
    clockwise = d/100 * 100 deg/s; the actual velocity and yaw rate follow with a first-order
    lag of time constant 0.3 s. Ignored while not flying, taking off or landing.
  * `stop` (zero sticks), `keepalive`, `streamon`, `streamoff`, `speed X` (10..100) answer `ok`;
    `battery?` -> integer percent, `speed?` -> integer cm/s, `time?` -> integer motor seconds,
    `sdk?` -> 20, `sn?` -> a 14-character serial, `wifi?` -> 90, `height?` -> integer dm.
  * Auto-land: flying and no command for --autoland-s seconds (15 s, SDK 3.0 guide) -> lands.
    As the guide says, `battery?` does not count as a command; garbage does not count either.
  * Battery drains at --battery-drain-pct-per-s while the motors run; at 0 % the Tello lands.

Output (stdout, one JSON object per line, flushed)
  {"event":"ready","t":0.0,"tellos":[...],"control_port":P}    once every socket is bound
  every --status-period-s per Tello:
  {"t":..,"tello":"127.0.0.2","sdk":true,"flying":true,"mode":"flying","pos":[x,y,z],
   "vel":[vx,vy,vz],"yaw_deg":ENU,"battery":87,"last":"rc 0 10 0 0","rc":[a,b,c,d],
   "silenced":false,"mocap":true,"counts":{"rc":..,"command":..,"error":..,"garbage":..,
   "ignored":..,"emergency":..},"events":[all event names so far, the last 64]}
  at once per event (takeoff, land, emergency, autoland, command, airborne, landed, silence,
  resume, battery, mocap): {"t":..,"tello":IP,"event":NAME,...}

Control port (UDP JSON, one object per datagram; each is answered with {"ok":true|false,...}):
  {"op":"silence","tello":IP}   stop answering, stop the state string, drop what it receives
  {"op":"resume","tello":IP}
  {"op":"battery","tello":IP,"pct":5}
  {"op":"mocap","tello":IP,"on":false[,"mode":"untracked"|"drop"]}  mark its rigid body
                                untracked (default) or leave it out of the frames
  {"op":"status"}               the reply carries "tellos":[status objects]
  {"op":"quit"}
"""

import argparse
import json
import math
import os
import select
import signal
import socket
import sys
import time

TAKEOFF_HEIGHT_M = 0.8
CLIMB_MPS = 1.0
DESCENT_MPS = 1.0
VMAX_MPS = 1.0
VZMAX_MPS = 1.0
YAW_RATE_MAX_DPS = 100.0
TAU_S = 0.3
STATE_PERIOD_S = 0.1
EVENTS_KEPT = 64


def now():
    return time.monotonic()


_stdout_gone = []


def emit(obj):
    """One JSON line on stdout, flushed (the reader must keep draining stdout)."""
    if _stdout_gone:
        return
    try:
        sys.stdout.write(json.dumps(obj, separators=(",", ":")) + "\n")
        sys.stdout.flush()
    except (BrokenPipeError, ValueError):
        _stdout_gone.append(1)
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except OSError:
            pass


def parse_addr(text, default_port, what):
    if ":" in text:
        host, port = text.rsplit(":", 1)
        try:
            return host, int(port)
        except ValueError:
            raise SystemExit(f"{what}: bad port in {text!r}")
    return text, default_port


class Tello:
    def __init__(self, ip, port, start, body_id, battery, drain, state_port, t0):
        self.ip = ip
        self.port = port
        self.body_id = body_id
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((ip, port))
        self.sock.setblocking(False)
        self.state_port = state_port
        self.state_dest = None
        self.sdk = False
        x, y, z, yaw_deg = start
        self.ground_z = z
        self.pos = [x, y, z]
        self.vel = [0.0, 0.0, 0.0]
        self.acc = [0.0, 0.0, 0.0]
        self.yaw = math.radians(yaw_deg)
        self.yaw0 = self.yaw
        self.yaw_rate = 0.0  # rad/s, ENU (counter-clockwise)
        self.rc = [0.0, 0.0, 0.0, 0.0]
        self.mode = "landed"  # landed | takingoff | flying | landing | emergency
        self.waiters = []  # addresses owed an `ok` when the manoeuvre ends
        self.battery = float(battery)
        self.drain = drain
        self.speed_cmps = 100
        self.motor_s = 0.0
        self.last_cmd_t = now()
        self.last = ""
        self.silenced = False
        self.mocap = True
        self.mocap_mode = "untracked"
        self.counts = {"rc": 0, "command": 0, "error": 0, "garbage": 0, "ignored": 0, "emergency": 0}
        self.events = []
        self.next_state_t = now()
        self.t0 = t0

    # -- output -----------------------------------------------------------------------------
    def event(self, name, **extra):
        self.events.append(name)
        del self.events[:-EVENTS_KEPT]
        obj = {"t": round(now() - self.t0, 3), "tello": self.ip, "event": name}
        obj.update(extra)
        emit(obj)

    def status(self):
        return {
            "t": round(now() - self.t0, 3),
            "tello": self.ip,
            "sdk": self.sdk,
            "flying": self.mode in ("takingoff", "flying", "landing"),
            "mode": self.mode,
            "pos": [round(v, 4) for v in self.pos],
            "vel": [round(v, 4) for v in self.vel],
            "yaw_deg": round(math.degrees(wrap(self.yaw)), 3),
            "battery": int(self.battery),
            "last": self.last,
            "rc": self.rc,
            "silenced": self.silenced,
            "mocap": self.mocap,
            "counts": self.counts,
            "events": self.events,
        }

    def reply(self, text, addr):
        if self.silenced:
            return
        try:
            self.sock.sendto(text.encode("ascii"), addr)
        except OSError:
            pass

    def state_string(self):
        # Tello frame: x forward / y right / z down at the start-up heading; yaw clockwise.
        c0, s0 = math.cos(self.yaw0), math.sin(self.yaw0)
        vx, vy, vz = self.vel
        vgx = vx * c0 + vy * s0
        vgy = vx * s0 - vy * c0
        vgz = -vz
        ax, ay, _ = self.acc
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        a_fwd = ax * c + ay * s
        a_right = ax * s - ay * c
        pitch = -math.degrees(math.atan2(a_fwd, 9.81))
        roll = math.degrees(math.atan2(a_right, 9.81))
        yaw_t = -math.degrees(wrap(self.yaw - self.yaw0))
        h_cm = max(0.0, (self.pos[2] - self.ground_z) * 100.0)
        return (
            "mid:-2;x:-200;y:-200;z:-200;mpry:0,0,0;"
            f"pitch:{round(pitch)};roll:{round(roll)};yaw:{round(yaw_t)};"
            f"vgx:{round(vgx * 10)};vgy:{round(vgy * 10)};vgz:{round(vgz * 10)};"
            f"templ:60;temph:63;tof:{round(h_cm) + 10};h:{round(h_cm)};bat:{int(self.battery)};"
            f"baro:{100.0 + self.pos[2]:.2f};time:{int(self.motor_s)};"
            f"agx:{a_fwd / 9.81 * 1000:.2f};agy:{a_right / 9.81 * 1000:.2f};agz:-1000.00;\r\n"
        )

    def send_state(self, t):
        if t < self.next_state_t:
            return
        self.next_state_t = max(self.next_state_t + STATE_PERIOD_S, t - STATE_PERIOD_S)
        if not self.sdk or self.silenced or self.state_dest is None:
            return
        try:
            self.sock.sendto(self.state_string().encode("ascii"), self.state_dest)
        except OSError:
            pass

    # -- input ------------------------------------------------------------------------------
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
            self.handle(data, addr)

    def handle(self, data, addr):
        try:
            text = data.decode("ascii").rstrip("\x00\r\n ").strip()
        except UnicodeDecodeError:
            text = None
        if not self.sdk:
            if text == "command":
                pass
            else:
                self.counts["ignored"] += 1
                return
        if text is None or not text or any(ord(ch) < 32 for ch in text):
            self.counts["garbage"] += 1
            self.reply("error", addr)
            return
        words = text.split()
        op = words[0]
        if op == "battery?" and len(words) == 1:
            self.last = text
            self.reply(str(int(self.battery)), addr)
            return
        if not self.execute(op, words[1:], addr):
            self.counts["error"] += 1
            self.reply("error", addr)
            return
        self.last = text
        self.last_cmd_t = now()

    def execute(self, op, args, addr):
        """Runs one command; False means `error` (nothing applied)."""
        flying = self.mode in ("takingoff", "flying", "landing")
        if op == "rc":
            if len(args) != 4:
                return False
            try:
                vals = [float(a) for a in args]
            except ValueError:
                return False
            if not all(math.isfinite(v) and -100.0 <= v <= 100.0 for v in vals):
                return False
            self.counts["rc"] += 1
            if self.mode == "flying":
                self.rc = vals
            return True
        if args and op not in ("speed",):
            return False
        if op == "command":
            self.counts["command"] += 1
            self.sdk = True
            self.state_dest = (addr[0], self.state_port)
            self.event("command", sender=f"{addr[0]}:{addr[1]}")
            self.reply("ok", addr)
        elif op == "takeoff":
            self.event("takeoff")
            if self.mode == "flying":
                self.reply("ok", addr)
            elif self.mode == "takingoff":
                self.waiters.append(addr)
            else:
                if self.battery <= 0:
                    return False
                self.mode = "takingoff"
                self.rc = [0.0, 0.0, 0.0, 0.0]
                self.waiters = [addr]
        elif op == "land":
            self.event("land")
            if self.mode == "landing":
                self.waiters.append(addr)
            elif flying:
                self.start_landing(addr)
            else:
                self.reply("ok", addr)
        elif op == "emergency":
            self.counts["emergency"] += 1
            self.event("emergency")
            self.motors_off("emergency")
            self.reply("ok", addr)
        elif op == "stop":
            self.rc = [0.0, 0.0, 0.0, 0.0]
            self.reply("ok", addr)
        elif op in ("keepalive", "streamon", "streamoff"):
            self.reply("ok", addr)
        elif op == "speed":
            if len(args) != 1:
                return False
            try:
                v = int(args[0])
            except ValueError:
                return False
            if not 10 <= v <= 100:
                return False
            self.speed_cmps = v
            self.reply("ok", addr)
        elif op == "speed?":
            self.reply(str(self.speed_cmps), addr)
        elif op == "time?":
            self.reply(str(int(self.motor_s)), addr)
        elif op == "sdk?":
            self.reply("20", addr)
        elif op == "sn?":
            self.reply("0TQZH77ED0%04d" % (self.body_id % 10000), addr)
        elif op == "wifi?":
            self.reply("90", addr)
        elif op == "height?":
            self.reply(str(round(max(0.0, self.pos[2] - self.ground_z) * 10)), addr)
        else:
            return False
        return True

    # -- motion -----------------------------------------------------------------------------
    def start_landing(self, addr):
        self.mode = "landing"
        self.rc = [0.0, 0.0, 0.0, 0.0]
        self.waiters = [addr] if addr is not None else []

    def finish(self, new_mode, event):
        self.mode = new_mode
        for a in self.waiters:
            self.reply("ok", a)
        self.waiters = []
        self.event(event)

    def motors_off(self, mode):
        self.mode = mode
        self.rc = [0.0, 0.0, 0.0, 0.0]
        self.vel = [0.0, 0.0, 0.0]
        self.acc = [0.0, 0.0, 0.0]
        self.yaw_rate = 0.0
        self.pos[2] = self.ground_z
        self.waiters = []

    def step(self, dt, autoland_s):
        t = now()
        motors = self.mode in ("takingoff", "flying", "landing")
        if motors:
            self.motor_s += dt
            self.battery = max(0.0, self.battery - self.drain * dt)
            if self.battery <= 0.0 and self.mode != "landing":
                self.event("autoland", reason="battery")
                self.start_landing(None)
            elif self.mode == "flying" and t - self.last_cmd_t > autoland_s:
                self.event("autoland", reason="no command for %.0f s" % autoland_s)
                self.start_landing(None)
        old = list(self.vel)
        if self.mode == "takingoff":
            target = self.ground_z + TAKEOFF_HEIGHT_M
            self.vel = [0.0, 0.0, CLIMB_MPS]
            self.pos[2] = min(target, self.pos[2] + CLIMB_MPS * dt)
            if self.pos[2] >= target - 1e-9:
                self.vel = [0.0, 0.0, 0.0]
                self.finish("flying", "airborne")
        elif self.mode == "landing":
            self.vel = [0.0, 0.0, -DESCENT_MPS]
            self.pos[2] = max(self.ground_z, self.pos[2] - DESCENT_MPS * dt)
            if self.pos[2] <= self.ground_z + 1e-9:
                self.vel = [0.0, 0.0, 0.0]
                self.yaw_rate = 0.0
                self.finish("landed", "landed")
        elif self.mode == "flying":
            a, b, c, d = self.rc
            cy, sy = math.cos(self.yaw), math.sin(self.yaw)
            fwd, right = b / 100.0 * VMAX_MPS, a / 100.0 * VMAX_MPS
            target = [fwd * cy + right * sy, fwd * sy - right * cy, c / 100.0 * VZMAX_MPS]
            k = 1.0 - math.exp(-dt / TAU_S)
            for i in range(3):
                self.vel[i] += (target[i] - self.vel[i]) * k
            self.yaw_rate += (-math.radians(d / 100.0 * YAW_RATE_MAX_DPS) - self.yaw_rate) * k
            for i in range(3):
                self.pos[i] += self.vel[i] * dt
            if self.pos[2] < self.ground_z:
                self.pos[2] = self.ground_z
                self.vel[2] = max(0.0, self.vel[2])
            self.yaw = wrap(self.yaw + self.yaw_rate * dt)
        if dt > 0:
            self.acc = [(self.vel[i] - old[i]) / dt for i in range(3)]

    def body(self):
        half = self.yaw / 2.0
        q = (math.cos(half), 0.0, 0.0, math.sin(half))
        return (self.body_id, tuple(self.pos), q, self.mocap)


def wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tello", action="append", required=True)
    p.add_argument("--state-port", type=int, default=8890)
    p.add_argument("--start", action="append", default=[])
    p.add_argument("--natnet-dest")
    p.add_argument("--natnet-command-bind")
    p.add_argument("--natnet-version", default="4.1")
    p.add_argument("--natnet-rate", type=float, default=120.0)
    p.add_argument("--up-axis", choices=["y", "z"], default="y")
    p.add_argument("--body-id", type=int, action="append", default=[])
    p.add_argument("--battery", type=float, default=87.0)
    p.add_argument("--battery-drain-pct-per-s", type=float, default=0.0)
    p.add_argument("--duration", type=float)
    p.add_argument("--control-port")
    p.add_argument("--autoland-s", type=float, default=15.0)
    p.add_argument("--status-period-s", type=float, default=0.1)
    # `--start -1,2,0,90` would look like an option to argparse: glue the value on.
    argv = []
    it = iter(sys.argv[1:])
    for a in it:
        if a == "--start":
            argv.append("--start=" + next(it, ""))
        else:
            argv.append(a)
    args = p.parse_args(argv)

    n = len(args.tello)
    if args.start and len(args.start) != n:
        raise SystemExit(f"--start given {len(args.start)} times for {n} Tellos")
    if args.body_id and len(args.body_id) != n:
        raise SystemExit(f"--body-id given {len(args.body_id)} times for {n} Tellos")
    starts = []
    for i in range(n):
        if args.start:
            try:
                vals = [float(v) for v in args.start[i].split(",")]
            except ValueError:
                raise SystemExit(f"--start {args.start[i]!r}: not numbers")
            if len(vals) != 4:
                raise SystemExit(f"--start {args.start[i]!r}: want X,Y,Z,YAW_DEG")
            starts.append(vals)
        else:
            starts.append([float(i), 0.0, 0.0, 0.0])
    body_ids = args.body_id or list(range(n))

    t0 = now()
    tellos = []
    by_ip = {}
    for i, spec in enumerate(args.tello):
        ip, port = parse_addr(spec, 8889, "--tello")
        try:
            t = Tello(ip, port, starts[i], body_ids[i], args.battery,
                      args.battery_drain_pct_per_s, args.state_port, t0)
        except OSError as e:
            raise SystemExit(f"--tello {spec}: cannot bind {ip}:{port}: {e}")
        tellos.append(t)
        by_ip[ip] = t

    natnet = None
    if args.natnet_dest:
        here = os.path.dirname(os.path.abspath(__file__))
        sys.path.insert(0, os.path.normpath(os.path.join(here, "../../../mocap/tests/peers")))
        from natnet_emulator import NatNetServer

        version = tuple(int(v) for v in args.natnet_version.split("."))
        cmd = parse_addr(args.natnet_command_bind, 1510, "--natnet-command-bind") if args.natnet_command_bind else None
        # Frames leave from the command socket's address, so a client that checks the
        # server's address accepts them (Motive sends both from one host).
        data_ip = cmd[0] if cmd is not None else "127.0.0.1"
        natnet = NatNetServer(
            data_dest=parse_addr(args.natnet_dest, 1511, "--natnet-dest"),
            command_bind=cmd,
            version=version,
            up_axis=args.up_axis,
            data_bind=(data_ip, 0),
        )

    control = None
    if args.control_port is not None:
        cip, cport = parse_addr(args.control_port, 0, "--control-port") if ":" in args.control_port \
            else ("127.0.0.1", int(args.control_port))
        control = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        control.bind((cip, cport))
        control.setblocking(False)

    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))

    emit({
        "event": "ready",
        "t": 0.0,
        "tellos": [f"{t.ip}:{t.port}" for t in tellos],
        "control_port": control.getsockname()[1] if control else None,
        "natnet": args.natnet_dest,
    })

    natnet_period = 1.0 / args.natnet_rate if args.natnet_rate > 0 else None
    next_natnet = now()
    next_status = now()
    last_step = now()
    step_period = 0.005
    socks = [t.sock for t in tellos]
    by_sock = {t.sock: t for t in tellos}
    if control:
        socks.append(control)

    while not stop:
        t = now()
        if args.duration is not None and t - t0 >= args.duration:
            break
        deadline = min(last_step + step_period, next_status, next_natnet if natnet else t + 1.0)
        timeout = max(0.0, deadline - t)
        try:
            ready, _, _ = select.select(socks, [], [], timeout)
        except InterruptedError:
            ready = []
        for s in ready:
            if s is control:
                quit_now = control_ops(control, by_ip, tellos)
                if quit_now:
                    stop.append(1)
            else:
                by_sock[s].receive()
        t = now()
        dt = t - last_step
        if dt >= step_period:
            dt = min(dt, 0.1)
            for tl in tellos:
                tl.step(dt, args.autoland_s)
            last_step = t
        for tl in tellos:
            tl.send_state(t)
        if natnet is not None and t >= next_natnet:
            bodies = [tl.body() for tl in tellos if tl.mocap or tl.mocap_mode == "untracked"]
            try:
                natnet.send_frame(bodies)
            except OSError:
                pass
            if hasattr(natnet, "poll"):
                natnet.poll()
            next_natnet = max(next_natnet + natnet_period, t - natnet_period)
        if t >= next_status:
            for tl in tellos:
                emit(tl.status())
            next_status = max(next_status + args.status_period_s, t)
    emit({"event": "exit", "t": round(now() - t0, 3)})


def control_ops(sock, by_ip, tellos):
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
                out["tellos"] = [t.status() for t in tellos]
            else:
                tl = by_ip.get(msg.get("tello"))
                if tl is None:
                    raise KeyError(f"no Tello {msg.get('tello')!r}")
                if op == "silence":
                    tl.silenced = True
                    tl.event("silence")
                elif op == "resume":
                    tl.silenced = False
                    tl.event("resume")
                elif op == "battery":
                    tl.battery = float(msg["pct"])
                    tl.event("battery", pct=tl.battery)
                elif op == "mocap":
                    tl.mocap = bool(msg["on"])
                    tl.mocap_mode = msg.get("mode", "untracked")
                    if tl.mocap_mode not in ("untracked", "drop"):
                        raise ValueError(f"mode {tl.mocap_mode!r}")
                    tl.event("mocap", on=tl.mocap, mode=tl.mocap_mode)
                else:
                    raise KeyError(f"unknown op {op!r}")
        except (ValueError, KeyError, TypeError, UnicodeDecodeError) as e:
            out = {"ok": False, "error": str(e)}
        try:
            sock.sendto(json.dumps(out).encode("utf-8"), addr)
        except OSError:
            pass


if __name__ == "__main__":
    main()
