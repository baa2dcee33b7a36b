#!/usr/bin/env python3
"""Writes the DBC description of the frame map (hal/socketcan/canopen.h, docs/can.md) for the
nodes, scaling and modes of a configuration, so candump captures decode to SI units with
cantools and other DBC tools. config/can/suture.dbc is this script's output for
config/hil_can.json; the HIL run regenerates it and fails if the committed copy differs.

  gen_dbc.py CONFIG.json [OUT.dbc]
"""
import json
import sys

ARMS = ["MTMR", "MTML", "PSM1", "PSM2"]
AXES = {"MTMR": 8, "MTML": 8, "PSM1": 7, "PSM2": 7}
PRISMATIC = {("PSM1", 2), ("PSM2", 2)}


def g(x):
    return "%.12g" % x


def message(lines, frame_id, name, length, sender, signals):
    lines.append("BO_ %d %s: %d %s" % (frame_id, name, length, sender))
    for sig in signals:
        sname, start, size, signed, scale, unit = sig
        lines.append(' SG_ %s : %d|%d@1%s (%s,0) [0|0] "%s" Controller' %
                     (sname, start, size, "-" if signed else "+", g(scale), unit))
    lines.append("")


def generate(config):
    can = config["hal"]["socketcan"]
    lines = ['VERSION "suture CANopen frame map"', "", "NS_ :", "", "BS_:", "",
             "BU_: Controller Drives Io Force", "", ""]
    message(lines, 0x000, "NMT", 2, "Controller",
            [("nmt_command", 0, 8, False, 1, ""), ("nmt_node", 8, 8, False, 1, "")])
    message(lines, 0x080, "SYNC", 0, "Controller", [])
    nodes = []
    for arm in ARMS:
        if not config["arms"][arm].get("present", True):
            continue
        a = can["arms"][arm]
        master = arm.startswith("MTM")
        for i in range(AXES[arm]):
            n = a["first_node"] + i
            unit = "m" if (arm, i) in PRISMATIC else "rad"
            effort_unit = "N" if (arm, i) in PRISMATIC else "N.m"
            tag = "%s_axis%d" % (arm, i)
            nodes.append(n)
            effort_lsb = a["current_lsb_A"] * a["torque_per_amp"][i]
            message(lines, 0x180 + n, "Feedback_" + tag, 8, "Drives", [
                ("position", 0, 32, True, 1.0 / a["counts_per_unit"][i], unit),
                ("velocity", 32, 16, True, a["velocity_lsb"][i], unit + "/s"),
                ("effort", 48, 16, True, effort_lsb, effort_unit)])
            if master and i == 7:
                pass  # the gripper is sensed, never driven
            elif master:
                message(lines, 0x200 + n, "TargetEffort_" + tag, 2, "Controller",
                        [("target_effort", 0, 16, True, effort_lsb, effort_unit)])
            elif can.get("slave_mode", "position") == "velocity":
                message(lines, 0x200 + n, "TargetVelocity_" + tag, 4, "Controller",
                        [("target_velocity", 0, 32, True, a["velocity_lsb"][i], unit + "/s")])
            else:
                message(lines, 0x200 + n, "TargetPosition_" + tag, 4, "Controller",
                        [("target_position", 0, 32, True, 1.0 / a["counts_per_unit"][i], unit)])
            message(lines, 0x280 + n, "Statusword_" + tag, 2, "Drives", [("statusword", 0, 16, False, 1, "")])
            message(lines, 0x300 + n, "Controlword_" + tag, 2, "Controller", [("controlword", 0, 16, False, 1, "")])
            message(lines, 0x080 + n, "Emcy_" + tag, 8, "Drives",
                    [("error_code", 0, 16, False, 1, ""), ("error_register", 16, 8, False, 1, "")])
    io = can["io"]["node"]
    nodes.append(io)
    bits = ["coag", "clutch", "camera", "camera_minus", "camera_plus", "bicoag", "operator_present"]
    message(lines, 0x180 + io, "Console_IO", 1, "Io", [(b, k, 1, False, 1, "") for k, b in enumerate(bits)])
    lsb = can["trocar"]["force_lsb_N"]
    for k, psm in enumerate(["PSM1", "PSM2"]):
        if not config["arms"][psm].get("present", True):
            continue
        n = can["trocar"][psm]["node"]
        nodes.append(n)
        message(lines, 0x180 + n, "TrocarForce_" + psm, 4, "Force",
                [("force_x", 0, 16, True, lsb, "N"), ("force_y", 16, 16, True, lsb, "N")])
    for n in sorted(nodes):
        message(lines, 0x700 + n, "Heartbeat_node%d" % n, 1, "Drives", [("nmt_state", 0, 8, False, 1, "")])
        message(lines, 0x580 + n, "SdoAnswer_node%d" % n, 8, "Drives",
                [("sdo_command", 0, 8, False, 1, ""), ("sdo_index", 8, 16, False, 1, ""),
                 ("sdo_subindex", 24, 8, False, 1, ""), ("sdo_data", 32, 32, False, 1, "")])
        message(lines, 0x600 + n, "SdoRequest_node%d" % n, 8, "Controller",
                [("sdo_command", 0, 8, False, 1, ""), ("sdo_index", 8, 16, False, 1, ""),
                 ("sdo_subindex", 24, 8, False, 1, ""), ("sdo_data", 32, 32, False, 1, "")])
    return "\n".join(lines) + "\n"


def main():
    if len(sys.argv) < 2:
        sys.stderr.write(__doc__)
        return 2
    text = generate(json.load(open(sys.argv[1])))
    if len(sys.argv) > 2:
        open(sys.argv[2], "w").write(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
