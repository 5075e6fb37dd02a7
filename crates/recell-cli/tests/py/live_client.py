"""A Foxglove WebSocket client for recell's live view (tests/live.rs).

Connects to the URL given (retrying while the server starts), subscribes
to every advertised channel (the events last: the server waits for that
subscription before the run starts), reads until the server closes, and
prints one JSON document: the channels as advertised and what each carried,
decoded by independent readers (ROS 2 CDR by mcap-ros2-support's decoder
from the advertised ros2msg schema, foxglove.Log by a protobuf wire reader
whose field numbers come from the advertised descriptor set, JSON as JSON).

Usage: live_client.py URL [DEADLINE_S]
"""

import asyncio
import base64
import json
import struct
import sys
import time

import websockets
from mcap_ros2._dynamic import generate_dynamic

EVENTS = "/recell/events"
KEEP_RAW = 200  # raw CDR payloads kept per topic (hex), for byte comparison


def varint(buf, i):
    shift = value = 0
    while True:
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if b < 0x80:
            return value, i


def fields(buf):
    """Protobuf wire format: (field number, wire type, value) triples."""
    i, out = 0, []
    while i < len(buf):
        key, i = varint(buf, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = varint(buf, i)
        elif wire == 1:
            value, i = buf[i:i + 8], i + 8
        elif wire == 2:
            n, i = varint(buf, i)
            value, i = buf[i:i + n], i + n
        elif wire == 5:
            value, i = buf[i:i + 4], i + 4
        else:
            raise ValueError(f"wire type {wire}")
        out.append((number, wire, value))
    return out


def message_fields(descriptor_set, message_name):
    """Field name -> number of `message_name` in a FileDescriptorSet."""
    for number, _, file_bytes in fields(descriptor_set):
        if number != 1:  # FileDescriptorSet.file
            continue
        package = ""
        for fnum, _, fval in fields(file_bytes):
            if fnum == 2:  # FileDescriptorProto.package
                package = fval.decode()
        for fnum, _, fval in fields(file_bytes):
            if fnum != 4:  # FileDescriptorProto.message_type
                continue
            name, numbers = None, {}
            for dnum, _, dval in fields(fval):
                if dnum == 1:
                    name = dval.decode()
                elif dnum == 2:  # DescriptorProto.field
                    fname = fnumber = None
                    for ffnum, _, ffval in fields(dval):
                        if ffnum == 1:
                            fname = ffval.decode()
                        elif ffnum == 3:
                            fnumber = ffval
                    numbers[fname] = fnumber
            if f"{package}.{name}" == message_name:
                return numbers
    raise KeyError(message_name)


def stamp_ns(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


async def main(url, deadline_s):
    deadline = time.monotonic() + deadline_s
    while True:
        try:
            ws = await websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.1)
    channels, by_sub, out = {}, {}, {}
    log_numbers = None
    decoders = {}
    async with ws:
        capabilities = None
        while not channels:
            msg = json.loads(await ws.recv())
            if msg.get("op") == "serverInfo":
                capabilities = msg.get("capabilities")
            elif msg.get("op") == "advertise":
                for c in msg["channels"]:
                    channels[c["id"]] = c
        order = sorted(channels.values(), key=lambda c: c["topic"] == EVENTS)
        subs = []
        for sub_id, c in enumerate(order):
            by_sub[sub_id] = c
            subs.append({"id": sub_id, "channelId": c["id"]})
            topic = c["topic"]
            out[topic] = {"count": 0, "log_times_ns": [], "messages": []}
            if c["schemaEncoding"] == "ros2msg":
                decoders[topic] = generate_dynamic(c["schemaName"], c["schema"])[c["schemaName"]]
            elif c["schemaName"] == "foxglove.Log":
                log_numbers = message_fields(base64.b64decode(c["schema"]), "foxglove.Log")
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        try:
            while time.monotonic() < deadline:
                data = await asyncio.wait_for(ws.recv(), timeout=max(0.1, deadline - time.monotonic()))
                if isinstance(data, str) or data[0] != 0x01:
                    continue
                sub_id, log_ns = struct.unpack_from("<IQ", data, 1)
                payload = data[13:]
                c = by_sub[sub_id]
                topic = c["topic"]
                rec = out[topic]
                rec["count"] += 1
                rec["log_times_ns"].append(log_ns)
                rec["messages"].append(decode(c, topic, payload, decoders, log_numbers, rec["count"]))
        except (websockets.ConnectionClosed, asyncio.TimeoutError):
            pass
    return {
        "capabilities": capabilities,
        "channels": [
            {k: c[k] for k in ("topic", "encoding", "schemaName", "schemaEncoding")} for c in channels.values()
        ],
        "topics": out,
    }


def decode(c, topic, payload, decoders, log_numbers, n):
    if c["encoding"] == "json":
        return json.loads(payload)
    if c["encoding"] == "cdr":
        m = decoders[topic](payload)
        d = {"raw": payload.hex() if n <= KEEP_RAW else None}
        if c["schemaName"] == "tf2_msgs/msg/TFMessage":
            d["frames"] = [[t.header.frame_id, t.child_frame_id] for t in m.transforms]
        elif c["schemaName"] == "visualization_msgs/msg/MarkerArray":
            d["markers"] = [[mk.ns, mk.id, mk.type, mk.action] for mk in m.markers]
            d["stamp_ns"] = stamp_ns(m.markers[0].header) if m.markers else None
        elif c["schemaName"] == "diagnostic_msgs/msg/DiagnosticArray":
            d["status"] = [[s.name, s.level, s.message] for s in m.status]
            d["stamp_ns"] = stamp_ns(m.header)
        return d
    if c["encoding"] == "protobuf":
        f = {num: val for num, _, val in fields(payload)}
        ts = dict((num, val) for num, _, val in fields(f.get(log_numbers["timestamp"], b"")))
        return {
            "sec": ts.get(1, 0),
            "nsec": ts.get(2, 0),
            "level": f.get(log_numbers["level"], 0),
            "message": f.get(log_numbers["message"], b"").decode(),
            "name": f.get(log_numbers["name"], b"").decode(),
        }
    raise ValueError(f"{topic}: encoding {c['encoding']}")


if __name__ == "__main__":
    result = asyncio.run(main(sys.argv[1], float(sys.argv[2]) if len(sys.argv) > 2 else 300.0))
    print(json.dumps(result))
