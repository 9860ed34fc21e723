"""A minimal Foxglove WebSocket client for tests (the ``websockets`` package): connect, read the
advertised channels, subscribe to some topics and collect their messages as (topic, log time,
payload bytes). Only ever connects to 127.0.0.1."""
import asyncio
import json
import struct
import time

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
MESSAGE_DATA = 0x01


async def _collect(port, topics, until, timeout_s, connect_s):
    import websockets
    deadline = time.monotonic() + connect_s
    while True:      # the server may not be up yet
        try:
            ws = await websockets.connect(f'ws://127.0.0.1:{port}', subprotocols=SUBPROTOCOLS, max_size=None,
                                          open_timeout=2)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.02)
    channels, got, subs = {}, [], {}
    end = time.monotonic() + timeout_s
    async with ws:
        while time.monotonic() < end and not until(got):
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=max(0.01, end - time.monotonic()))
            except (TimeoutError, websockets.ConnectionClosed):
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get('op') == 'advertise':
                    for ch in msg['channels']:
                        channels[ch['topic']] = ch
                    want = [t for t in topics if t in channels and t not in subs.values()]
                    if want:
                        new = [{'id': len(subs) + i + 1, 'channelId': channels[t]['id']} for i, t in enumerate(want)]
                        for s, t in zip(new, want):
                            subs[s['id']] = t
                        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': new}))
            elif frame and frame[0] == MESSAGE_DATA:
                sub, log_ns = struct.unpack_from('<IQ', frame, 1)
                got.append((subs[sub], log_ns, bytes(frame[13:])))
    return channels, got


def collect(port, topics, until=lambda got: False, timeout_s=30.0, connect_s=30.0):
    """(advertised channels by topic, [(topic, log_ns, payload)]) from the server on 127.0.0.1:port,
    subscribed to ``topics``, until ``until(messages)`` is true, the server closes, or ``timeout_s``."""
    return asyncio.run(_collect(port, topics, until, timeout_s, connect_s))
