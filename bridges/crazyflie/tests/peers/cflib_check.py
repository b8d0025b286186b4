#!/usr/bin/env python3
"""Drives one emulated Crazyflie with cflib (PyPI, `udp://` driver) and prints what it observes,
one JSON object per line ({"check": NAME, ...}); the Rust test asserts on them. The emulator's
true state comes from its control port ({"op": "status"}).

Usage: cflib_check.py --uri udp://127.0.0.1:P --control 127.0.0.1:C --cache DIR
Each wait is "until the condition holds, at most N s" and reports what it saw either way.
"""

import argparse
import json
import logging
import socket
import sys
import time

import cflib.crtp
from cflib.crazyflie import Crazyflie
from cflib.crazyflie.log import LogConfig
from cflib.crazyflie.syncCrazyflie import SyncCrazyflie
from cflib.crazyflie.syncLogger import SyncLogger


def out(check, **kw):
    sys.stdout.write(json.dumps({"check": check, **kw}) + "\n")
    sys.stdout.flush()


class Emulator:
    def __init__(self, addr, cf_name):
        self.addr = addr
        self.cf_name = cf_name
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(2.0)

    def status(self):
        self.sock.sendto(b'{"op":"status"}', self.addr)
        reply = json.loads(self.sock.recv(65536))
        return next(s for s in reply["cfs"] if s["cf"] == self.cf_name)

    def wait(self, pred, limit_s, send=None):
        """Poll the status until pred(status) holds (calling send() each round), at most limit_s."""
        end = time.monotonic() + limit_s
        while True:
            if send is not None:
                send()
            st = self.status()
            if pred(st) or time.monotonic() > end:
                return st
            time.sleep(0.05)


def near(a, b, tol):
    return all(abs(x - y) <= tol for x, y in zip(a, b))


def read_log(scf, names, n=3):
    conf = LogConfig(name="check", period_in_ms=50)
    for name in names:
        conf.add_variable(name, "float")
    rows = []
    with SyncLogger(scf, conf) as logger:
        for entry in logger:
            rows.append(entry[1])
            if len(rows) >= n:
                break
    return rows


def check_connection(cf):
    out("connected", protocol=cf.platform.get_protocol_version(),
        log_toc=sum(len(g) for g in cf.log.toc.toc.values()),
        param_toc=sum(len(g) for g in cf.param.toc.toc.values()),
        has_x="x" in cf.log.toc.toc.get("stateEstimate", {}),
        estimator=cf.param.values.get("stabilizer", {}).get("estimator"))


def check_params(cf, emu):
    before = cf.param.get_value("stabilizer.estimator")
    cf.param.set_value("stabilizer.estimator", 2)
    cf.param.set_value("locSrv.extPosStdDev", 0.02)
    st = emu.wait(lambda s: s["params"]["stabilizer.estimator"] == 2
                  and abs(s["params"]["locSrv.extPosStdDev"] - 0.02) < 1e-6, 3.0)
    # set_value is asynchronous: cflib's cache takes the value from the Crazyflie's answer
    end = time.monotonic() + 3.0
    while time.monotonic() < end and (cf.param.get_value("stabilizer.estimator") != "2"
                                      or abs(float(cf.param.get_value("locSrv.extPosStdDev")) - 0.02) > 1e-6):
        time.sleep(0.02)
    ro_error = None
    try:
        cf.param.set_value("firmware.revision0", 1)
    except AttributeError as e:
        ro_error = str(e)
    out("params", before=before, after=cf.param.get_value("stabilizer.estimator"),
        std=float(cf.param.get_value("locSrv.extPosStdDev")),
        emu_estimator=st["params"]["stabilizer.estimator"],
        emu_std=st["params"]["locSrv.extPosStdDev"], ro_error=ro_error,
        revision=cf.param.get_value("firmware.revision0"))


def check_supervisor(cf):
    out("supervisor", bitfield=cf.supervisor.read_bitfield(), can_fly=cf.supervisor.can_fly,
        flying=cf.supervisor.is_flying, locked=cf.supervisor.is_locked)


def check_extpos_ground(scf, emu):
    cf = scf.cf
    truth = emu.status()["pos"]
    shifted = [truth[0] + 0.3, truth[1] - 0.2, truth[2]]
    cf.extpos.send_extpos(*shifted)
    time.sleep(0.1)
    est = read_log(scf, ["stateEstimate.x", "stateEstimate.y", "stateEstimate.z"])[-1]
    out("extpos_ground", truth=truth, sent=shifted,
        est=[est["stateEstimate.x"], est["stateEstimate.y"], est["stateEstimate.z"]])
    cf.extpos.send_extpos(*truth)  # the estimate back on the truth
    time.sleep(0.1)


def check_hl(scf, emu):
    cf = scf.cf
    hl = cf.high_level_commander
    start = emu.status()["pos"]
    hl.takeoff(0.5, 1.0)
    st = emu.wait(lambda s: abs(s["pos"][2] - 0.5) < 0.03 and abs(s["vel"][2]) < 0.05, 6.0)
    out("hl_takeoff", start=start, pos=st["pos"], flying=st["flying"], mode=st["mode"])
    target = [start[0] + 0.5, start[1] + 0.4, 0.7]
    hl.go_to(target[0], target[1], target[2], 0.0, 1.5)
    st = emu.wait(lambda s: near(s["pos"], target, 0.03) and near(s["vel"], [0, 0, 0], 0.05), 8.0)
    est = read_log(scf, ["stateEstimate.x", "stateEstimate.y", "stateEstimate.z"])[-1]
    out("hl_go_to", target=target, pos=st["pos"],
        est=[est["stateEstimate.x"], est["stateEstimate.y"], est["stateEstimate.z"]],
        flying_bit=cf.supervisor.is_flying)
    hl.land(0.0, 1.5)
    st = emu.wait(lambda s: not s["motors"] and s["pos"][2] < 0.02, 8.0)
    out("hl_land", pos=st["pos"], motors=st["motors"], planner=st["planner"])


def check_low_level(scf, emu):
    cf = scf.cf
    c = cf.commander
    base = emu.status()["pos"]
    hold = [base[0], base[1], 0.4]
    st = emu.wait(lambda s: near(s["pos"], hold, 0.03) and near(s["vel"], [0, 0, 0], 0.05), 6.0,
                  send=lambda: c.send_position_setpoint(hold[0], hold[1], hold[2], 0.0))
    out("position_setpoint", target=hold, pos=st["pos"], mode=st["mode"], last=st["last"])

    x0 = st["pos"][0]
    t_end = time.monotonic() + 1.0
    while time.monotonic() < t_end:
        c.send_velocity_world_setpoint(0.4, 0.0, 0.0, 0.0)
        time.sleep(0.02)
    st = emu.status()
    out("velocity_setpoint", x0=x0, pos=st["pos"], vel=st["vel"], last=st["last"])

    # extpos under a position hold: the estimate says +0.2 m in x, so the drone moves -0.2 m.
    hold = [st["pos"][0], st["pos"][1], 0.4]
    st = emu.wait(lambda s: near(s["pos"], hold, 0.03) and near(s["vel"], [0, 0, 0], 0.05), 6.0,
                  send=lambda: c.send_position_setpoint(hold[0], hold[1], hold[2], 0.0))
    truth = st["pos"]

    def shifted_extpos():
        now = emu_truth[0]
        cf.extpos.send_extpos(now[0] + 0.2, now[1], now[2])
        c.send_position_setpoint(hold[0], hold[1], hold[2], 0.0)

    emu_truth = [truth]

    def send():
        shifted_extpos()
        emu_truth[0] = emu.status()["pos"]

    st = emu.wait(lambda s: abs(s["pos"][0] - (hold[0] - 0.2)) < 0.03 and abs(s["vel"][0]) < 0.05,
                  6.0, send=send)
    out("extpos_hold", hold=hold, before=truth, pos=st["pos"], est=st["est"])

    # stop streaming: the emulator's commander watchdog levels out, then cuts the motors
    st = emu.wait(lambda s: not s["motors"], 5.0)
    out("watchdog", motors=st["motors"], events=st["events"][-6:], pos=st["pos"])


def check_full_state_and_stop(scf, emu):
    cf = scf.cf
    c = cf.commander
    base = emu.status()["pos"]
    target = [base[0], base[1], 0.3]
    st = emu.wait(lambda s: near(s["pos"], target, 0.03) and near(s["vel"], [0, 0, 0], 0.05), 6.0,
                  send=lambda: c.send_full_state_setpoint(target, [0, 0, 0], [0, 0, 0],
                                                          [0, 0, 0, 1], 0, 0, 0))
    out("full_state", target=target, pos=st["pos"], last=st["last"])
    c.send_stop_setpoint()
    st = emu.wait(lambda s: not s["motors"] and s["pos"][2] < 0.01, 4.0)
    out("stop_setpoint", motors=st["motors"], pos=st["pos"])


def check_emergency(scf, emu):
    cf = scf.cf
    cf.supervisor.send_emergency_stop()
    st = emu.wait(lambda s: s["locked"], 2.0)
    out("emergency", locked=st["locked"], locked_bit=cf.supervisor.is_locked,
        can_fly=cf.supervisor.can_fly)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--uri", required=True)
    ap.add_argument("--control", required=True)
    ap.add_argument("--cache", required=True)
    args = ap.parse_args()
    logging.basicConfig(level=logging.ERROR)
    host, port = args.control.rsplit(":", 1)
    emu = Emulator((host, int(port)), args.uri[len("udp://"):])
    cflib.crtp.init_drivers()
    t0 = time.monotonic()
    with SyncCrazyflie(args.uri, cf=Crazyflie(rw_cache=args.cache)) as scf:
        scf.wait_for_params()
        out("open_link", seconds=round(time.monotonic() - t0, 3))
        check_connection(scf.cf)
        check_params(scf.cf, emu)
        check_supervisor(scf.cf)
        check_extpos_ground(scf, emu)
        check_hl(scf, emu)
        check_low_level(scf, emu)
        check_full_state_and_stop(scf, emu)
        check_emergency(scf, emu)
    out("done", emu_counts=emu.status()["counts"])


if __name__ == "__main__":
    main()
