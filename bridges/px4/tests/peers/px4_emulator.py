#!/usr/bin/env python3
"""A small PX4 stand-in on pymavlink, for the bridge tests (an independent MAVLink stack).

It sends to the bridge's udpin port the way PX4 SITL does, and behaves like PX4 for what the
bridge uses:
* HEARTBEAT at 2 Hz (quadrotor, PX4 autopilot, custom mode: main mode in bits 16-23, sub mode
  in 24-31; SAFETY_ARMED in base_mode when armed);
* COMMAND_LONG: DO_SET_MODE (param1 base mode with CUSTOM_MODE_ENABLED, param2 main mode,
  param3 sub mode), COMPONENT_ARM_DISARM (param2 21196 forces), NAV_LAND; answered with
  COMMAND_ACK; OFFBOARD is refused (with a STATUSTEXT first) unless setpoints have streamed for
  more than 1 s;
* SET_POSITION_TARGET_LOCAL_NED / SET_ATTITUDE_TARGET: integrated kinematically in NED while
  armed in OFFBOARD (position: first-order approach capped at 3 m/s; velocity: followed;
  acceleration: integrated); AUTO.LAND descends at 1 m/s and disarms on the ground;
* LOCAL_POSITION_NED at 50 Hz, ATTITUDE_QUATERNION at 10 Hz, EXTENDED_SYS_STATE at 5 Hz,
  BATTERY_STATUS at 1 Hz;
* offboard loss as PX4 (User Guide "Offboard Mode", spec section 8): when no setpoint arrived
  for COM_OF_LOSS_T (--of-loss-s, PX4's default 1.0 s) the vehicle leaves OFFBOARD and runs
  COM_OBL_ACT (--obl-act: land = AUTO.LAND, PX4's default 0; hold = AUTO.LOITER); it never
  goes back to OFFBOARD by itself, only on a new DO_SET_MODE.

With --signing-key HEX (32 bytes, as PX4's MAV_SIGN_CFG with a key set) it signs everything it
sends with pymavlink's MAVLink 2 signing and drops every message that is unsigned or signed
with another key ("rejected N unsigned/badly signed" lines on stdout).

Usage: px4_emulator.py --port P [--sysid N] [--never-ack-arm] [--of-loss-s S]
                       [--obl-act land|hold] [--signing-key HEX] [--duration S]
It prints one line per event on stdout ("mode offboard", "armed", ...) and exits when stdin
closes or after --duration seconds. A line "stall S" on stdin makes it drop every setpoint it
receives for S seconds (a stalled setpoint stream, as PX4 sees it).
"""

import argparse
import math
import os
import select
import sys
import time

os.environ["MAVLINK20"] = "1"
try:
    from pymavlink import mavutil  # noqa: E402
except ImportError:
    print("px4_emulator: pymavlink is not installed (pip install pymavlink==2.4.50)", file=sys.stderr)
    sys.exit(3)

MAIN_MANUAL = 1
MAIN_AUTO = 4
MAIN_OFFBOARD = 6
SUB_AUTO_LOITER = 3
SUB_AUTO_LAND = 6
FORCE_MAGIC = 21196.0

IGNORE_POS = 1 | 2 | 4
IGNORE_VEL = 8 | 16 | 32
IGNORE_ACC = 64 | 128 | 256
IGNORE_YAW = 1024


def log(*a):
    print(*a, flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--sysid", type=int, default=1)
    ap.add_argument("--never-ack-arm", action="store_true")
    ap.add_argument("--deny-arm", default=None, help="refuse arming with this reason (ack first, then the text)")
    ap.add_argument("--of-loss-s", type=float, default=1.0)
    ap.add_argument("--obl-act", choices=["land", "hold"], default="land")
    ap.add_argument("--signing-key", default=None)
    ap.add_argument("--duration", type=float, default=120.0)
    args = ap.parse_args()

    m = mavutil.mavlink_connection(
        "udpout:127.0.0.1:%d" % args.port, source_system=args.sysid, source_component=1
    )
    mv = mavutil.mavlink
    if args.signing_key:
        m.setup_signing(
            bytes.fromhex(args.signing_key),
            sign_outgoing=True,
            allow_unsigned_callback=lambda _mav, _msg_id: False,
        )
    rejected_reported = 0

    main_mode, sub_mode = MAIN_MANUAL, 0
    armed = False
    pos = [0.0, 0.0, 0.0]  # NED
    vel = [0.0, 0.0, 0.0]
    yaw = 0.0
    sp = None  # (mask, pos, vel, acc, yaw)
    stream_start = None
    last_sp = None
    landed = True
    stall_until = 0.0
    mute_pos_until = 0.0
    text_id = [0]

    def statustext(severity, text):
        """PX4's way: a text longer than 50 bytes goes out in 50-byte chunks sharing an id."""
        data = text.encode()
        if len(data) < 50:
            m.mav.statustext_send(severity, data, 0, 0)
            return
        text_id[0] = (text_id[0] % 65535) + 1
        for seq, i in enumerate(range(0, len(data) + 1, 50)):
            m.mav.statustext_send(severity, data[i : i + 50], text_id[0], seq)

    t0 = time.monotonic()
    next_hb = next_pos = next_att = next_ext = next_bat = t0
    last_step = t0

    def ack(cmd, result):
        m.mav.command_ack_send(cmd, result)

    def custom_mode():
        return (main_mode << 16) | (sub_mode << 24)

    while True:
        now = time.monotonic()
        if now - t0 > args.duration:
            break
        r, _, _ = select.select([sys.stdin], [], [], 0)
        if r:
            line = sys.stdin.readline()
            if not line:
                break
            words = line.split()
            if len(words) == 2 and words[0] == "stall":
                stall_until = now + float(words[1])
                log("stalling setpoints for %s s" % words[1])
            if len(words) == 2 and words[0] == "mute-position":
                mute_pos_until = now + float(words[1])
                log("no LOCAL_POSITION_NED for %s s" % words[1])
        # Receive everything pending.
        while True:
            try:
                msg = m.recv_match(blocking=False)
            except mavutil.mavlink.MAVError:
                continue
            if msg is None:
                break
            t = msg.get_type()
            if t == "BAD_DATA":
                continue
            if t in ("SET_POSITION_TARGET_LOCAL_NED", "SET_ATTITUDE_TARGET"):
                if msg.target_system != args.sysid or now < stall_until:
                    continue
                if last_sp is None or now - last_sp > 0.5:
                    stream_start = now
                last_sp = now
                if t == "SET_POSITION_TARGET_LOCAL_NED":
                    sp = (
                        msg.type_mask,
                        [msg.x, msg.y, msg.z],
                        [msg.vx, msg.vy, msg.vz],
                        [msg.afx, msg.afy, msg.afz],
                        msg.yaw,
                    )
                else:
                    sp = None  # attitude: hold (not integrated)
            elif t == "COMMAND_LONG":
                if msg.target_system != args.sysid:
                    continue
                c = msg.command
                if c == mv.MAV_CMD_DO_SET_MODE:
                    want = int(msg.param2)
                    if not (int(msg.param1) & mv.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
                        ack(c, mv.MAV_RESULT_DENIED)
                    elif want == MAIN_OFFBOARD:
                        streamed = 0.0 if stream_start is None or now - last_sp > 0.5 else now - stream_start
                        if streamed > 1.0:
                            main_mode, sub_mode = MAIN_OFFBOARD, 0
                            log("mode offboard after %.2f s of stream" % streamed)
                            ack(c, mv.MAV_RESULT_ACCEPTED)
                        else:
                            m.mav.statustext_send(
                                mv.MAV_SEVERITY_CRITICAL, b"Offboard refused: no setpoint stream"
                            )
                            log("offboard refused (stream %.2f s)" % streamed)
                            ack(c, mv.MAV_RESULT_TEMPORARILY_REJECTED)
                    else:
                        main_mode, sub_mode = want, int(msg.param3)
                        ack(c, mv.MAV_RESULT_ACCEPTED)
                elif c == mv.MAV_CMD_COMPONENT_ARM_DISARM:
                    if msg.param1 == 1.0:
                        if args.never_ack_arm:
                            log("arm request ignored")
                            continue
                        if args.deny_arm:
                            # PX4 acks first; the reason follows in STATUSTEXT chunks.
                            ack(c, mv.MAV_RESULT_TEMPORARILY_REJECTED)
                            statustext(mv.MAV_SEVERITY_CRITICAL, args.deny_arm)
                            log("arming denied")
                            continue
                        armed = True
                        log("armed")
                        ack(c, mv.MAV_RESULT_ACCEPTED)
                    else:
                        if landed or msg.param2 == FORCE_MAGIC:
                            armed = False
                            log("disarmed%s" % (" (forced)" if msg.param2 == FORCE_MAGIC else ""))
                            ack(c, mv.MAV_RESULT_ACCEPTED)
                        else:
                            m.mav.statustext_send(mv.MAV_SEVERITY_CRITICAL, b"Disarming denied: not landed")
                            ack(c, mv.MAV_RESULT_DENIED)
                elif c == mv.MAV_CMD_NAV_LAND:
                    main_mode, sub_mode = MAIN_AUTO, SUB_AUTO_LAND
                    log("land")
                    ack(c, mv.MAV_RESULT_ACCEPTED)
                else:
                    ack(c, mv.MAV_RESULT_UNSUPPORTED)

        if args.signing_key and m.mav.signing.reject_count + m.mav.signing.badsig_count > rejected_reported:
            rejected_reported = m.mav.signing.reject_count + m.mav.signing.badsig_count
            if rejected_reported in (1, 10, 100):
                log("rejected %d unsigned/badly signed" % rejected_reported)

        # Offboard loss: after COM_OF_LOSS_T without setpoints, run COM_OBL_ACT.
        if main_mode == MAIN_OFFBOARD and (last_sp is None or now - last_sp > args.of_loss_s):
            if args.obl_act == "land" and armed and not landed:
                main_mode, sub_mode = MAIN_AUTO, SUB_AUTO_LAND
                log("offboard lost -> AUTO.LAND")
            else:
                main_mode, sub_mode = MAIN_AUTO, SUB_AUTO_LOITER
                log("offboard lost -> AUTO.LOITER")

        # Kinematics.
        dt = now - last_step
        last_step = now
        if armed and main_mode == MAIN_OFFBOARD and sp is not None:
            mask, p_sp, v_sp, a_sp, yaw_sp = sp
            if (mask & IGNORE_POS) != IGNORE_POS:
                # Position (possibly partial: velocity-horizontal uses z only).
                for k in range(3):
                    if not mask & (1 << k):
                        v = (p_sp[k] - pos[k]) / 0.3
                        vel[k] = max(-3.0, min(3.0, v))
            if (mask & IGNORE_VEL) != IGNORE_VEL:
                for k in range(3):
                    if not mask & (8 << k):
                        vel[k] = v_sp[k]
            if (mask & IGNORE_ACC) != IGNORE_ACC:
                for k in range(3):
                    if not mask & (64 << k):
                        vel[k] += a_sp[k] * dt
            if not mask & IGNORE_YAW:
                yaw = yaw_sp
        elif armed and main_mode == MAIN_AUTO and sub_mode == SUB_AUTO_LAND:
            vel = [0.0, 0.0, 1.0]
        else:
            vel = [0.0, 0.0, 0.0]
        if not armed:
            vel = [0.0, 0.0, 0.0]
        for k in range(3):
            pos[k] += vel[k] * dt
        if pos[2] >= 0.0:
            pos[2] = 0.0
            if vel[2] > 0:
                vel[2] = 0.0
            if not landed:
                log("touchdown at %.2f %.2f" % (pos[0], pos[1]))
            landed = True
            if main_mode == MAIN_AUTO and sub_mode == SUB_AUTO_LAND and armed:
                armed = False
                log("disarmed (landed)")
        elif pos[2] < -0.1:
            landed = False

        # Telemetry.
        boot_ms = int((now - t0) * 1000) & 0xFFFFFFFF
        if now >= next_hb:
            next_hb = now + 0.5
            base = mv.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mv.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
            m.mav.heartbeat_send(
                mv.MAV_TYPE_QUADROTOR, mv.MAV_AUTOPILOT_PX4, base, custom_mode(),
                mv.MAV_STATE_ACTIVE if armed else mv.MAV_STATE_STANDBY,
            )
        if now >= next_pos and now < mute_pos_until:
            next_pos = now + 0.02
        elif now >= next_pos:
            next_pos = now + 0.02
            m.mav.local_position_ned_send(boot_ms, pos[0], pos[1], pos[2], vel[0], vel[1], vel[2])
        if now >= next_att:
            next_att = now + 0.1
            m.mav.attitude_quaternion_send(
                boot_ms, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2), 0.0, 0.0, 0.0
            )
        if now >= next_ext:
            next_ext = now + 0.2
            if landed:
                ls = mv.MAV_LANDED_STATE_ON_GROUND
            elif main_mode == MAIN_AUTO and sub_mode == SUB_AUTO_LAND:
                ls = mv.MAV_LANDED_STATE_LANDING
            else:
                ls = mv.MAV_LANDED_STATE_IN_AIR
            m.mav.extended_sys_state_send(mv.MAV_VTOL_STATE_UNDEFINED, ls)
        if now >= next_bat:
            next_bat = now + 1.0
            m.mav.battery_status_send(
                0, mv.MAV_BATTERY_FUNCTION_ALL, mv.MAV_BATTERY_TYPE_LIPO, 2500,
                [12600] + [65535] * 9, -1, -1, -1, 87,
            )
        time.sleep(0.002)


if __name__ == "__main__":
    main()
