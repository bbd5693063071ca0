#!/usr/bin/env python3
"""One episode against topoq-server over zenoh, with the JSON of README.md.

Usage: python3 episode.py [ENDPOINT [BRAIN]]
  ENDPOINT: or TOPOQ_ENDPOINT; default tcp/127.0.0.1:7447
  BRAIN: or TOPOQ_BRAIN; default "default"
Exits non-zero when no daemon gives an OK reply (an error reply, or none in
time) or on a bad reply. With several daemons, each may answer: an OK reply
wins over the others' unknown_brain. Like the Rust client, it declares the
agent's liveliness token (so the daemon drops the agent's session when the
script ends) and asks again, within the timeout, a query that got nothing
or only unknown_brain (zenoh ends a query at once while no route to the
daemon is up yet).
"""
import json
import os
import random
import sys
import time

import zenoh

AGENT = "python-example"
STEPS = 10
TIMEOUT_S = 5.0
# First pause before asking again; it doubles up to the second.
REASK_PAUSE_S = 0.025
REASK_PAUSE_MAX_S = 0.4


def error_code(text):
    """The error code of a daemon's error reply, or None."""
    try:
        return json.loads(text)["error"]["code"]
    except (ValueError, KeyError, TypeError):
        return None


def query(session, key, payload=None):
    """A zenoh get; returns the JSON of an OK reply, or exits on an error or no reply.

    Every daemon on the network may answer: one that does not serve the brain
    replies "unknown_brain" beside the OK reply of the one that does. So all
    replies are read and an OK reply wins; an error other than unknown_brain
    is reported at once. Nothing, or only unknown_brain, is asked again (the
    same bytes: a step retried with its own episode and seq is answered from
    the daemon's cache) until TIMEOUT_S is up.
    """
    kwargs = {}
    if payload is not None:
        kwargs["payload"] = json.dumps(payload)
        kwargs["encoding"] = zenoh.Encoding.APPLICATION_JSON
    deadline = time.monotonic() + TIMEOUT_S
    pause = REASK_PAUSE_S
    unknown = None
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            break
        errors = []
        for reply in session.get(key, timeout=left, **kwargs):
            if reply.ok is not None:
                return json.loads(reply.ok.payload.to_string())
            text = reply.err.payload.to_string()
            if text != "Timeout":  # zenoh's own: no answer in time, not a refusal
                errors.append(text)
        refusals = [e for e in errors if error_code(e) != "unknown_brain"]
        if refusals:
            sys.exit(f"error reply from {key}: {refusals[0]}")
        unknown = errors[0] if errors else unknown
        time.sleep(min(pause, max(0.0, deadline - time.monotonic())))
        pause = min(2 * pause, REASK_PAUSE_MAX_S)
    if unknown is not None:
        sys.exit(f"error reply from {key}: {unknown}")
    sys.exit(f"no reply from {key} within {TIMEOUT_S} s (is the daemon up?)")


def main():
    endpoint = sys.argv[1] if len(sys.argv) > 1 else os.environ.get(
        "TOPOQ_ENDPOINT", "tcp/127.0.0.1:7447")
    brain = sys.argv[2] if len(sys.argv) > 2 else os.environ.get("TOPOQ_BRAIN", "default")
    config = zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")

    with zenoh.open(config) as session:
        # The agent's presence, as SPEC.md section 5 has the client declare:
        # the daemon drops the agent's session when the token goes.
        token = session.liveliness().declare_token(f"topoq/v1/{brain}/agents/{AGENT}")
        info = query(session, f"topoq/v1/{brain}/info")
        print(f"brain {info['brain']}: method {info['method']}, "
              f"sensor_dim {info['sensor_dim']}, learner_steps {info['learner_steps']}")
        dim = info["sensor_dim"]

        step_key = f"topoq/v1/{brain}/step/{AGENT}"
        episode = time.time_ns()  # from the clock (ns): never the daemon's current one
        reward = None               # seq 0 starts the episode
        for seq in range(STEPS + 1):
            last = seq == STEPS
            request = {
                "v": 1, "episode": episode, "seq": seq,
                "sensors": [round(random.random(), 3) for _ in range(dim)],
                "reward": 1.0 if last else reward,
                "done": "terminated" if last else None,
                "mode": "learn",
            }
            reply = query(session, step_key, request)
            if (reply.get("episode"), reply.get("seq")) != (episode, seq):
                sys.exit(f"reply for the wrong step: {reply}")
            if last:
                if reply["action"] is not None:
                    sys.exit(f"episode end returned an action: {reply}")
                print(f"seq {seq:2}: done, learner_steps {reply['learner_steps']}")
            else:
                action = [round(a, 4) for a in reply["action"]]
                print(f"seq {seq:2}: action {action} cell {reply['cell']} "
                      f"q {reply['q']:.3f} explored {reply['explored']}")
            reward = 0.1  # what the made-up world pays for the action just taken
        token.undeclare()


if __name__ == "__main__":
    try:
        main()
    except zenoh.ZError as e:
        sys.exit(f"zenoh: {e}")
