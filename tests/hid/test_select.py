from __future__ import annotations

import pytest

from bridge.errors import InputError
from bridge.hid.kind import DeviceKind
from bridge.hid.select import (
    DEFAULT_SELECTOR,
    DeviceInfo,
    NameSelector,
    PathSelector,
    SerialSelector,
    UsageSelector,
    VidPidSelector,
    parse_selector,
    select_devices,
)


def entry(path: str, vid: int, pid: int, page: int = 1, usage: int = 2, **kw: object) -> dict[str, object]:
    e: dict[str, object] = {
        "path": path.encode(),
        "vendor_id": vid,
        "product_id": pid,
        "serial_number": "",
        "release_number": 0x0111,
        "manufacturer_string": "Logitech",
        "product_string": "USB Receiver",
        "usage_page": page,
        "usage": usage,
        "interface_number": 1,
        "bus_type": 1,
    }
    e.update(kw)
    return e


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("046d:c52b", VidPidSelector(0x046D, 0xC52B)),
        ("046D:C52B", VidPidSelector(0x046D, 0xC52B)),
        ("46d:c52b", VidPidSelector(0x046D, 0xC52B)),
        ("046d:c52b:AB12:CD", VidPidSelector(0x046D, 0xC52B, "AB12:CD")),
        ("vidpid:047d:2041", VidPidSelector(0x047D, 0x2041)),
        ("serial:0123ABC", SerialSelector("0123ABC")),
        ("path:/dev/hidraw3", PathSelector("/dev/hidraw3")),
        ("/dev/hidraw7", PathSelector("/dev/hidraw7")),
        ("name:SlimBlade", NameSelector("SlimBlade")),
        ("product:Expert Mouse", NameSelector("Expert Mouse")),
        ("Kensington", NameSelector("Kensington")),
        ("mouse", UsageSelector(1, 2)),
        ("usage:mouse", UsageSelector(1, 2)),
        ("usage:pointer", UsageSelector(1, 1)),
        ("usage:0x01:0x02", UsageSelector(1, 2)),
        ("usage:1:2", UsageSelector(1, 2)),
        ("0xff00:0x01", UsageSelector(0xFF00, 1)),
        ("usage:multi-axis", UsageSelector(1, 8)),
        ("usage:Multi-Axis", UsageSelector(1, 8)),
        ("multi-axis", UsageSelector(1, 8)),
        ("usage:joystick", UsageSelector(1, 4)),
        ("joystick", UsageSelector(1, 4)),
        ("usage:gamepad", UsageSelector(1, 5)),
        ("gamepad", UsageSelector(1, 5)),
        ("usage:0x01:0x08", UsageSelector(1, 8)),
        ("0x01:0x08", UsageSelector(1, 8)),
        ("046d:c626", VidPidSelector(0x046D, 0xC626)),
        ("054c:05c4", VidPidSelector(0x054C, 0x05C4)),
    ],
)
def test_parse_selector(text: str, expected: object) -> None:
    assert parse_selector(text) == expected


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "device selector '': empty selector"),
        ("zz46:c52b", "device selector 'zz46:c52b': unknown selector kind 'zz46' "
                      "(vid:pid, serial:, path:, name:, usage:)"),
        ("046d:c5x2", "device selector '046d:c5x2': product ID 'c5x2' is not 1-4 hex digits"),
        ("046d:12345", "device selector '046d:12345': product ID '12345' is not 1-4 hex digits"),
        ("046d:c52b:", "device selector '046d:c52b:': empty serial after VID:PID:"),
        ("vidpid:046d", "device selector 'vidpid:046d': expected VID:PID (e.g. 046d:c52b)"),
        ("serial:", "device selector 'serial:': nothing after serial:"),
        ("usage:keyboardish", "device selector 'usage:keyboardish': "
                              "usage must be mouse, pointer, multi-axis, joystick, gamepad or PAGE:USAGE "
                              "(e.g. 0x01:0x08)"),
        ("usage:multiaxis", "device selector 'usage:multiaxis': usage must be mouse, pointer, multi-axis, "
                            "joystick, gamepad or PAGE:USAGE (e.g. 0x01:0x08)"),
        ("usage:0x01:0x10000", "device selector 'usage:0x01:0x10000': usage '0x10000' is outside 0..0xffff"),
        ("usage:", "device selector 'usage:': nothing after usage:"),
        ("usage:0x01:zz", "device selector 'usage:0x01:zz': usage 'zz' is not a number (0x01 or 1)"),
        ("usage:0x10000:1", "device selector 'usage:0x10000:1': usage page '0x10000' is outside 0..0xffff"),
    ],
)  # fmt: skip
def test_parse_errors_name_the_selector(text: str, message: str) -> None:
    with pytest.raises(InputError) as exc:
        parse_selector(text)
    assert str(exc.value) == message


def test_str_round_trips() -> None:
    for text in (
        "046d:c52b",
        "046d:c52b:XY",
        "serial:S1",
        "path:/dev/hidraw2",
        "name:ball",
        "usage:0x01:0x02",
    ):
        sel = parse_selector(text)
        assert parse_selector(str(sel)) == sel


def test_device_info_from_enumerate_handles_missing_strings() -> None:
    info = DeviceInfo.from_enumerate(
        {"path": b"/dev/hidraw1", "vendor_id": 0x47D, "product_id": 0x2041, "serial_number": None,
         "manufacturer_string": None, "product_string": "SlimBlade", "usage_page": 1, "usage": 2,
         "interface_number": 0}
    )  # fmt: skip
    assert info == DeviceInfo(b"/dev/hidraw1", 0x47D, 0x2041, "", "", "SlimBlade", 1, 2, 0, 0, 0)
    assert info.vid_pid == "047d:2041"
    assert info.describe() == "/dev/hidraw1 047d:2041 SlimBlade"
    assert info.is_pointer


def test_select_one_per_path_preferring_the_pointer_collection() -> None:
    # A receiver: hidraw lists one entry per top-level collection; hidraw1 has keyboard-ish
    # consumer control listed before the mouse collection.
    entries = [
        entry("/dev/hidraw0", 0x046D, 0xC534, 1, 6, interface_number=0),
        entry("/dev/hidraw1", 0x046D, 0xC534, 0x0C, 1),
        entry("/dev/hidraw1", 0x046D, 0xC534, 1, 2),
        entry("/dev/hidraw2", 0x046D, 0xC534, 0xFF00, 1, interface_number=2),
        entry("/dev/hidraw3", 0x047D, 0x2041, product_string="SlimBlade Trackball", serial_number="S1"),
    ]
    devices = [DeviceInfo.from_enumerate(e) for e in entries]
    got = select_devices(devices, parse_selector("046d:c534"))
    assert [(d.path, d.usage_page, d.usage) for d in got] == [
        (b"/dev/hidraw0", 1, 6),
        (b"/dev/hidraw1", 1, 2),
        (b"/dev/hidraw2", 0xFF00, 1),
    ]
    assert [d.path for d in select_devices(devices, DEFAULT_SELECTOR)] == [b"/dev/hidraw1", b"/dev/hidraw3"]
    assert [d.path for d in select_devices(devices, parse_selector("slimblade"))] == [b"/dev/hidraw3"]
    assert [d.path for d in select_devices(devices, parse_selector("serial:S1"))] == [b"/dev/hidraw3"]
    assert [d.path for d in select_devices(devices, parse_selector("047d:2041:S2"))] == []
    assert [d.path for d in select_devices(devices, parse_selector("/dev/hidraw2"))] == [b"/dev/hidraw2"]
    assert [d.path for d in select_devices(devices, parse_selector("usage:0xff00:1"))] == [b"/dev/hidraw2"]


def test_kind_of_each_collection() -> None:
    kinds = {
        (1, 2): DeviceKind.POINTER,
        (1, 1): DeviceKind.POINTER,
        (1, 8): DeviceKind.MULTI_AXIS,
        (1, 4): DeviceKind.JOYSTICK,
        (1, 5): DeviceKind.GAMEPAD,
        (1, 6): None,
        (0x0C, 1): None,
        (0xFF00, 8): None,
    }
    for (page, usage), kind in kinds.items():
        assert DeviceInfo.from_enumerate(entry("/dev/hidraw0", 1, 2, page, usage)).kind is kind


def test_select_keeps_a_paths_pointer_then_axis_collection() -> None:
    # A receiver with a SpaceMouse's multi-axis collection and a mouse on one node, and a game pad whose
    # node also lists a consumer-control collection before its game pad collection.
    entries = [
        entry("/dev/hidraw0", 0x256F, 0xC652, 1, 8),
        entry("/dev/hidraw0", 0x256F, 0xC652, 1, 2),
        entry("/dev/hidraw1", 0x054C, 0x05C4, 0x0C, 1),
        entry("/dev/hidraw1", 0x054C, 0x05C4, 1, 5),
        entry("/dev/hidraw2", 0x046D, 0xC626, 1, 8, product_string="SpaceNavigator"),
        entry("/dev/hidraw3", 0x046D, 0xC283, 1, 4, product_string="WingMan Force 3D"),
    ]
    devices = [DeviceInfo.from_enumerate(e) for e in entries]

    def pick(text: str) -> list[tuple[str, int, int]]:
        return [(d.path_str, d.usage_page, d.usage) for d in select_devices(devices, parse_selector(text))]

    assert pick("256f:c652") == [("/dev/hidraw0", 1, 2)]  # the mouse, as before
    assert pick("usage:multi-axis") == [("/dev/hidraw0", 1, 8), ("/dev/hidraw2", 1, 8)]
    assert pick("054c:05c4") == [("/dev/hidraw1", 1, 5)]  # the game pad, not the consumer control
    assert pick("gamepad") == [("/dev/hidraw1", 1, 5)]
    assert pick("usage:joystick") == [("/dev/hidraw3", 1, 4)]
    assert pick("usage:0x01:0x08") == pick("multi-axis")
    assert pick("046d:c626") == [("/dev/hidraw2", 1, 8)]
    assert pick("name:wingman") == [("/dev/hidraw3", 1, 4)]


@pytest.mark.parametrize(
    "device", ["usage:multi-axis", "usage:joystick", "gamepad", "046d:c626", "0x01:0x08"]
)
def test_the_config_takes_the_same_selectors(device: str) -> None:
    from bridge.cli._rig import check_input_device
    from bridge.config import parse_config

    check_input_device(parse_config(f'[input]\ndevice = "{device}"\n', "rig.toml"))


def test_a_bad_config_selector_names_the_file_and_key() -> None:
    from bridge.cli._rig import check_input_device
    from bridge.config import parse_config

    with pytest.raises(InputError) as exc:
        check_input_device(parse_config('[input]\ndevice = "usage:spacemouse"\n', "rig.toml"))
    assert str(exc.value) == (
        "rig.toml: input.device: device selector 'usage:spacemouse': usage must be mouse, pointer, "
        "multi-axis, joystick, gamepad or PAGE:USAGE (e.g. 0x01:0x08)"
    )
