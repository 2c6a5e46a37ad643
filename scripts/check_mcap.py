"""Reads an lsmdp MCAP record with the `mcap` package from PyPI (a reader
independent of ours) and checks it against the JSON Lines record it was
converted from: channel names, schemas, message counts and contents.

Usage: python check_mcap.py RECORD.mcap RECORD.jsonl
"""
import json
import sys

from mcap.reader import make_reader

TOPICS = ["/world/state", "/world/action", "/yellow/belief", "/red/belief", "/solver/stats"]


def check(mcap_path, jsonl_path):
    with open(jsonl_path) as f:
        lines = [json.loads(line) for line in f]
    header, ticks = lines[0], lines[1:]
    with open(mcap_path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        assert sorted(channels) == sorted(TOPICS), f"channels {sorted(channels)}"
        for topic, channel in channels.items():
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == "jsonschema", f"{topic}: schema encoding {schema.encoding}"
            assert channel.message_encoding == "json", f"{topic}: message encoding {channel.message_encoding}"
            assert json.loads(schema.data)["type"] == "object", f"{topic}: schema is not an object schema"
        got = {t: [] for t in TOPICS}
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            got[channel.topic].append((message.log_time, json.loads(message.data)))
        for topic in TOPICS:
            assert len(got[topic]) == len(ticks), f"{topic}: {len(got[topic])} messages for {len(ticks)} ticks"
            assert summary.statistics.channel_message_counts[channels[topic].id] == len(ticks), topic
        for i, tick in enumerate(ticks):
            for topic in TOPICS:
                log_time, body = got[topic][i]
                assert body["tick"] == tick["tick"] == i, f"{topic} message {i} is of tick {body['tick']}"
                assert log_time == i * 1_000_000_000, f"{topic} tick {i} logged at {log_time}"
            assert got["/world/state"][i][1]["state"] == tick["state"], f"tick {i}: state"
            action = got["/world/action"][i][1]
            for key in ["actions", "defaulted", "clash", "next_state"]:
                assert action[key] == tick[key], f"tick {i}: {key}"
            assert got["/yellow/belief"][i][1]["belief"] == tick["beliefs"][0], f"tick {i}: yellow's belief"
            assert got["/red/belief"][i][1]["belief"] == tick["beliefs"][1], f"tick {i}: red's belief"
            assert got["/solver/stats"][i][1]["solves"] == tick["solves"], f"tick {i}: solves"
        headers = [m for m in reader.iter_metadata() if m.name == "lsmdp.record.header"]
        assert len(headers) == 1, f"{len(headers)} header metadata records"
        assert json.loads(headers[0].metadata["line"]) == header, "the header differs"
    print(f"{mcap_path}: {len(ticks)} ticks on {len(TOPICS)} channels match {jsonl_path}")


if __name__ == "__main__":
    try:
        check(sys.argv[1], sys.argv[2])
    except AssertionError as e:
        print(f"{sys.argv[1]}: {e}", file=sys.stderr)
        sys.exit(1)
