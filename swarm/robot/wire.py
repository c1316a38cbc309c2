"""A robot's decode of its observation: the message read in one compiled call, the deliveries left packed.

:func:`decode_obs` gives what :func:`swarm.protocol.decode_obs` gives (the same observation, the same
refusals, raised as the same ProtocolError), except that the deliveries come as a
:class:`swarm.robot.batch_merge.Inbox`: the blob, its framing checked, not yet taken apart. The agent's
merge reads the built-ins' payloads where they lie (one C call, ``batch_merge.merge_inbox``); a plug-in, or
any step that wants messages one by one, gets the very list ``decode_deliveries`` gives
(``Inbox.messages``). At 64 robots a tick's blob holds ~63 messages: taking it apart into tuples, checking
each and then joining the payloads again for the merge was most of a runtime robot's decode.

The compiled reader (swarm.robot.kernels_wire_c) takes the one layout world writes for a tick after 0
(swarm.protocol.encode_obs_fields, no setup, no sightings) and declines everything else, which then goes
through the msgpack path with the blob scanned alone (or, when that declines too, decoded by msgpack, which
accepts or refuses it exactly as before). With the kernels off (``MAZESWARM_KERNELS=0``, or not loaded yet:
a robot loads them with its agent, after tick 0) this is :func:`swarm.protocol.decode_obs` itself.
"""

from __future__ import annotations

import ctypes
import struct
import threading

from swarm import protocol as P
from swarm.protocol import Observation
from swarm.robot import batch_merge
from swarm.robot.batch_merge import Inbox

#: wire_obs' outputs: v e t r x y w W H n, the deliveries' offset and size, lo hi mine wrapped, k; then its
#: inputs, the bounds on robot ids and episodes.
_OUT = 17
_read = struct.Struct(f"{_OUT}q").unpack_from
_new, _setattr = object.__new__, object.__setattr__
_scratch = threading.local()  # one output array per thread (Zenoh may run callbacks in several)


def _out() -> tuple[ctypes.Array, ctypes.c_void_p]:
    try:
        return _scratch.out
    except AttributeError:
        arr = (ctypes.c_int64 * (_OUT + 2))()
        arr[_OUT], arr[_OUT + 1] = P.MAX_TEAM, P.MAX_EPISODES
        _scratch.out = got = (arr, ctypes.c_void_p(ctypes.addressof(arr)))
        return got


def decode_obs(data: bytes) -> tuple[P.Observation, Inbox | list[tuple[int, bytes]]]:
    """-> (observation, its deliveries: an Inbox, or with the kernels off the list).

    Raises:
        swarm.protocol.ProtocolError: As swarm.protocol.decode_obs, for the same messages.
    """
    lib = batch_merge.lib
    if lib is None or type(data) is not bytes or len(data) > P.MAX_MESSAGE_BYTES:
        return P.decode_obs(data)
    wire_obs, wire_scan = lib.wire[:2]  # (kernels_wire_c.declare: no argument converted)
    arr, addr = _out()
    if wire_obs(data, len(data), addr) == 0:
        _, e, t, r, x, y, w, W, H, n, off, size, lo, hi, mine, wrapped, k = _read(arr)
        # swarm.protocol._observation's object, its fields set as one dict (a call with keywords costs more)
        obs = _new(Observation)
        _setattr(obs, "__dict__", {"t": t, "robot": r, "x": x, "y": y, "walls": w, "width": W, "height": H,
                                   "n_robots": n, "setup": None, "episode": e, "sightings": ()})
        return obs, Inbox(data[off:off + size], k, lo, hi, mine, wrapped, r)
    obs, blob = P.decode_obs_blob(data)  # tick 0, sightings, or a message the reader does not vouch for
    k = wire_scan(blob, len(blob), obs.robot, addr, None, None, None)
    if k < 0:
        return obs, P.decode_deliveries(blob)  # the list, or the refusal, as ever
    lo, hi, mine, wrapped = _read(arr)[:4]
    return obs, Inbox(blob, k, lo, hi, mine, wrapped, obs.robot)
