"""MAVLink 2 signing end to end: ``bridge run --mavlink udpout:...`` with ``mavlink.signing_key_file``
(a passphrase file, relative to the config) sends to a ground station that listens (pymavlink,
``udpin``) with the same passphrase's key, as MAVProxy's ``signing setup`` makes it. Signed frames
are taken; unsigned ones, ones signed with another key and replayed ones are refused (counted in
SYS_STATUS's errors_count1) and move nothing."""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest
from pymavlink.dialects.v20 import common as c

from bridge.frontends.mavlink.signing import signing_key, signing_timestamp
from tests.frontends.mavlink.gcs import NAN, TICK, Gcs, Rig, running_rig

R = math.radians
PASSPHRASE = "correct horse battery staple"


@pytest.fixture(scope="module")
def signed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Rig, Gcs]]:
    tmp = tmp_path_factory.mktemp("mavsign")
    (tmp / "key.txt").write_text(PASSPHRASE + "\n")
    gcs = Gcs("udpin:127.0.0.1:0", key=signing_key(PASSPHRASE))
    port = gcs.link.port.getsockname()[1]
    try:
        with running_rig(tmp, f"udpout:127.0.0.1:{port}", mavlink={"signing_key_file": "key.txt"}) as rig:
            yield rig, gcs
    finally:
        gcs.close()


def frame(msg: object, mav: object) -> bytes:
    data: bytes = msg.pack(mav)  # type: ignore[attr-defined]
    mav.seq = (mav.seq + 1) % 256  # type: ignore[attr-defined]
    return data


def test_signed_frames_both_ways(signed: tuple[Rig, Gcs]) -> None:
    rig, gcs = signed
    hb = gcs.recv("HEARTBEAT", lambda m: m.get_srcComponent() == 154)  # udpout: sent before any reply
    assert hb._signed and hb.type == 26  # an unsigned one would not even parse here
    assert gcs.request(280, "GIMBAL_MANAGER_INFORMATION")._signed
    assert gcs.pitchyaw(10.0, -10.0) == 0
    rig.wait_servo(10.0, 10.0)


def test_unsigned_wrongly_signed_and_replayed_frames_are_refused(signed: tuple[Rig, Gcs]) -> None:
    rig, gcs = signed
    assert gcs.pitchyaw(0.0, 0.0) == 0
    rig.wait_servo(0.0, 0.0)
    refused0 = gcs.request(1, "SYS_STATUS").errors_count1
    setpoint = c.MAVLink_gimbal_manager_set_pitchyaw_message(1, 154, 0, 1, R(20.0), R(-30.0), NAN, NAN)
    unsigned = c.MAVLink(None, 255, 190)
    stranger = c.MAVLink(None, 255, 190)
    stranger.signing.secret_key = signing_key("another passphrase")
    stranger.signing.sign_outgoing = True
    stranger.signing.timestamp = signing_timestamp(1.0e10)  # far ahead: it must not move the window
    stranger.signing.link_id = gcs.mav.signing.link_id  # of the genuine stream
    gcs.link.write(frame(setpoint, unsigned))
    gcs.link.write(frame(setpoint, stranger))
    # a genuine frame, then the very same bytes again: the replay is refused
    genuine = frame(
        c.MAVLink_gimbal_manager_set_pitchyaw_message(1, 154, 0, 1, 0.0, R(-5.0), NAN, NAN), gcs.mav
    )
    gcs.link.write(genuine)
    rig.wait_servo(5.0, 0.0)
    gcs.link.write(genuine)  # replayed
    assert rig.still() == pytest.approx((5.0, 0.0), abs=1.5 * TICK)
    assert gcs.request(1, "SYS_STATUS").errors_count1 - refused0 == 3
    assert gcs.pitchyaw(0.0, -15.0) == 0  # and the genuine ground station goes on
    rig.wait_servo(15.0, 0.0)
