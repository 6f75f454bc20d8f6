"""The per-protocol strategies, the item-by-item block read, the scan's late-answer window and the config
text edit: pure or with a scripted link, no pty."""

from __future__ import annotations

from typing import Any

import pytest

from bridge.config import JointConfig, parse_config
from bridge.config_text import check_only_limits_changed, format_deg, set_joint_limits
from bridge.errors import InputError
from bridge.servo.errors import ServoError
from bridge.servo.protocols import PROTOCOL_1, PROTOCOL_2, other_protocol, protocol_of
from bridge.servo.rig_setup import make_joints, read_block
from bridge.servo.scan import worst_case_s


def test_each_protocol_says_what_differs() -> None:
    assert protocol_of(2) is PROTOCOL_2 and protocol_of(1) is PROTOCOL_1
    assert other_protocol(PROTOCOL_2) is PROTOCOL_1
    with pytest.raises(ValueError, match="no Dynamixel protocol 3"):
        protocol_of(3)
    assert (PROTOCOL_2.max_id, PROTOCOL_1.max_id) == (252, 253)
    assert PROTOCOL_2.group_reads and not PROTOCOL_1.group_reads
    assert PROTOCOL_2.has_watchdog and not PROTOCOL_1.has_reboot
    assert (PROTOCOL_2.goal_item, PROTOCOL_1.goal_item) == ((116, 4), (30, 2))
    assert (PROTOCOL_2.firmware_address, PROTOCOL_1.firmware_address) == (6, 2)
    assert PROTOCOL_2.scan_bauds == (
        9600,
        57600,
        115200,
        1_000_000,
        2_000_000,
        3_000_000,
        4_000_000,
        4_500_000,
    )
    assert PROTOCOL_2.baud_supported(57600) and not PROTOCOL_2.baud_supported(57143)
    assert PROTOCOL_1.baud_supported(57600) and PROTOCOL_1.baud_supported(57143)
    assert PROTOCOL_2.refusal(0x07) and not PROTOCOL_2.refusal(0x80)
    assert PROTOCOL_1.refusal(0x08) and not PROTOCOL_1.refusal(0x24)  # range error; overheat/overload
    assert PROTOCOL_2.error_number(0x87) == 7 and PROTOCOL_1.error_number(0x08) == 0
    assert PROTOCOL_2.decode_hardware_error(0x24) == ("overheating", "overload")
    assert PROTOCOL_1.describe_error(0x08) == "range error"
    assert PROTOCOL_2.shutdown_mask(("overheating", "electrical_shock", "overload")) == 0x34
    assert PROTOCOL_1.shutdown_mask(("overheating", "electrical_shock", "overload")) == 0x24


class RefusingLink:
    """A link whose servo refuses reads across undefined addresses (Access Error), item reads work."""

    def __init__(self, table: Any) -> None:
        self.table = table
        self.reads: list[tuple[int, int]] = []

    def read(self, servo_id: int, address: int, length: int) -> bytes:
        self.reads.append((address, length))
        items = [it for it in self.table.items if it.address == address and it.size == length]
        if not items:
            raise ServoError(servo_id, 0x07, 2, f"a Read of {length} bytes at {address}")
        return bytes((address + k) & 0xFF for k in range(length))


def test_a_block_refused_with_access_error_is_read_item_by_item() -> None:
    (joint,) = make_joints([JointConfig()])
    link = RefusingLink(joint.table)
    block = read_block(link, joint, 64, 35)  # type: ignore[arg-type]
    assert link.reads[0] == (64, 35)
    assert (64, 1) in link.reads and (70, 1) in link.reads and (98, 1) in link.reads
    assert block[0] == 64 and block[70 - 64] == 70 and block[98 - 64] == 98
    assert block[66 - 64] == 0  # an undefined gap reads 0
    assert block[76 - 64 : 78 - 64] == bytes((76, 77))  # a two-byte item in place


def test_other_refusals_are_not_retried() -> None:
    (joint,) = make_joints([JointConfig()])

    class Link:
        def read(self, servo_id: int, address: int, length: int) -> bytes:
            raise ServoError(servo_id, 0x04, 2, "a Read")

    with pytest.raises(ServoError, match="Data Range Error"):
        read_block(Link(), joint, 64, 35)  # type: ignore[arg-type]


def test_the_scan_waits_for_the_worst_case_of_the_highest_id_heard() -> None:
    # the e-manual's (SDK's) broadcast ping window, for IDs 0..id: 14 bytes and 3 ms each, plus 16 ms
    assert worst_case_s(2, 1_000_000) == pytest.approx(3 * 14 * 10 / 1e6 + 0.009 + 0.016)
    assert worst_case_s(252, 1_000_000) == pytest.approx(253 * 14 * 10 / 1e6 + 0.759 + 0.016)


TEXT = """# my rig
[bus]
port = "/tmp/x"

[[joints]]  # the pan
name = "pan"
id = 1
axis = "pan"

# the tilt follows
[[joints]]
name = "tilt"
id = 2
axis = "tilt"
min_deg = -60.0             # the low stop
max_deg = 85.0              # the high stop

[motion]
rate_hz = 100.0
"""


def test_the_config_text_keeps_everything_but_the_two_values() -> None:
    out = set_joint_limits(TEXT, 1, -43.904, 69.88)
    assert out == TEXT.replace("-60.0             #", "-43.9             #").replace(
        "85.0              #", "69.88             #"
    )
    check_only_limits_changed(parse_config(TEXT), out, 1, "x")
    out2 = set_joint_limits(TEXT, 0, -95.9, 105.04)  # not in the file: added under its table
    assert 'axis = "pan"\nmin_deg = -95.9\nmax_deg = 105.04\n\n# the tilt follows\n' in out2
    cfg = check_only_limits_changed(parse_config(TEXT), out2, 0, "x")
    assert (cfg.joints[0].min_deg, cfg.joints[0].max_deg) == (-95.9, 105.04)
    with pytest.raises(InputError, match="joints\\[2\\] is not a \\[\\[joints\\]\\] table"):
        set_joint_limits(TEXT, 2, 0, 1)
    assert (format_deg(5.0), format_deg(-95.904), format_deg(12.345)) == ("5.0", "-95.9", "12.35")
