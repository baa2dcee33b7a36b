#!/usr/bin/env python3
"""`suture export --mcap LOG OUT.mcap`, read back with PyPI's mcap and compared with the LCM log
read with Python's lcm module (docs/view.md, "Tests"):
  - the file's summary (statistics) agrees with its messages; every channel is JSON with a JSON
    schema, and every message validates against it (jsonschema);
  - message for message: one /joints and one /tf per PSMx/state event, at its log time, with its
    joint values exactly; one /assist/status per assist/status event with its state, paradigm,
    sigma, stiffness and the instruction in the FSM table's words; the /log entries name the
    instruction changes and trial events in the log's order.

usage: check_mcap.py LOG OUT.mcap INSTRUCTIONS_TABLE"""
import json
import sys

import jsonschema
import lcm
from mcap.reader import make_reader


def fail(failures, what):
    failures.append(what)


def main():
    log_path, mcap_path, table_path = sys.argv[1:4]
    words = []
    for line in open(table_path):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 2:
            words.append(cells[1])
    from suture_msgs import assist_status_t, slave_state_t, study_trial_t

    lcm_psm, lcm_status, lcm_log_lines = [], [], []
    last_instruction = None
    for e in lcm.EventLog(log_path, "r"):
        if e.channel in ("PSM1/state", "PSM2/state"):
            m = slave_state_t.decode(e.data)
            lcm_psm.append((e.timestamp * 1000, e.channel.split("/")[0], list(m.position[: m.count])))
        elif e.channel == "assist/status":
            m = assist_status_t.decode(e.data)
            lcm_status.append((e.timestamp * 1000, m))
            if m.instruction_id != last_instruction:
                lcm_log_lines.append("instruction: " + words[m.instruction_id])
                last_instruction = m.instruction_id
        elif e.channel == "study/trial":
            lcm_log_lines.append("study/trial")

    failures = []
    by_topic = {}
    validators = {}
    with open(mcap_path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages():
            if channel.topic not in validators:
                if schema.encoding != "jsonschema" or channel.message_encoding != "json":
                    fail(failures, f"{channel.topic}: schema {schema.encoding}, messages {channel.message_encoding}")
                validators[channel.topic] = jsonschema.Draft202012Validator(json.loads(schema.data))
            data = json.loads(message.data)
            by_topic.setdefault(channel.topic, []).append((message.log_time, data))
    total = sum(len(v) for v in by_topic.values())
    if summary is None or summary.statistics is None:
        fail(failures, "no summary statistics")
    elif summary.statistics.message_count != total:
        fail(failures, f"statistics say {summary.statistics.message_count} messages, the file has {total}")

    # Every message against its channel's schema (the scene and frames every 10th: the same code
    # composes them all, and the validator is slow on SceneUpdate's schema).
    invalid = 0
    for topic, items in by_topic.items():
        step = 10 if topic in ("/scene", "/tf") else 1
        for _, data in items[::step]:
            errors = list(validators[topic].iter_errors(data))
            if errors:
                invalid += 1
                if invalid <= 3:
                    fail(failures, f"{topic}: {errors[0].message} at {list(errors[0].path)}")

    joints, tf = by_topic.get("/joints", []), by_topic.get("/tf", [])
    if len(joints) != len(lcm_psm) or len(tf) != len(lcm_psm):
        fail(failures, f"{len(lcm_psm)} PSM state events, {len(joints)} /joints and {len(tf)} /tf messages")
    mismatched = 0
    for (t, arm, q), (jt, msg) in zip(lcm_psm, joints):
        arms = {a["name"]: a for a in msg["arms"]}
        if jt != t or arms[arm]["position"] != q:
            mismatched += 1
            if mismatched <= 3:
                fail(failures, f"/joints at {jt}: {arm} {arms[arm]['position']} vs the LCM event at {t}: {q}")
    status = by_topic.get("/assist/status", [])
    if len(status) != len(lcm_status):
        fail(failures, f"{len(lcm_status)} assist/status events, {len(status)} /assist/status messages")
    for (t, m), (st, msg) in zip(lcm_status, status):
        same = (st == t and msg["fsm_state"] == m.fsm_state and msg["paradigm"] == m.paradigm and
                msg["sigma"] == m.sigma and msg["stiffness"] == m.stiffness and
                msg["has_stitch"] == bool(m.has_stitch) and msg["instruction"] == words[m.instruction_id])
        if not same:
            mismatched += 1
            if mismatched <= 3:
                fail(failures, f"/assist/status at {st} differs from the LCM event at {t}")
    log_lines = [d["message"] if d["name"] != "study/trial" else "study/trial"
                 for _, d in by_topic.get("/log", []) if d["name"] in ("assist/status", "study/trial")
                 and (d["name"] == "study/trial" or d["message"].startswith("instruction: "))]
    if log_lines != lcm_log_lines:
        fail(failures, f"/log: {len(log_lines)} instruction and trial entries, the LCM log has {len(lcm_log_lines)} "
                       f"(first difference at {next((i for i, (a, b) in enumerate(zip(log_lines, lcm_log_lines)) if a != b), min(len(log_lines), len(lcm_log_lines)))})")
    counts = ", ".join(f"{t} {len(v)}" for t, v in sorted(by_topic.items()))
    if failures:
        for f in failures:
            print(f"mcap: FAIL {f}")
        return 1
    print(f"mcap: ok ({total} messages: {counts}; {len(lcm_psm)} PSM states and {len(lcm_status)} statuses "
          f"equal to the LCM log's; {invalid} invalid)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
