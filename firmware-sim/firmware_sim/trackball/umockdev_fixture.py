"""Write an umockdev testbed for simulated USB HID trackballs.

Under ``umockdev-run`` (LD_PRELOAD), cython-hidapi's ``hidraw`` module then enumerates, opens and reads
the device exactly as it would a real one. The fixture directory holds:

- ``trackball.umockdev``: the sysfs chain per device: hidrawN -> HID device (``report_descriptor``,
  ``HID_ID``, ``HID_NAME``, ``HID_UNIQ``) -> USB interface (``bInterfaceNumber``) -> USB device
  (``idVendor``, ``idProduct``, ``manufacturer``, ``product``, ``serial``);
- ``hidrawN.ioctl``: the HIDIOCGRDESCSIZE / HIDIOCGRDESC replies;
- ``hidrawN.script``: one ``r <delay-ms> <bytes>`` record per input report;
- ``fixture.json``: the nodes and files, read by ``firmware-sim trackball run``.

umockdev caveats (umockdev 0.17): a script record's delay counts whole milliseconds from the previous
record, and the device is a byte stream, not a datagram queue: records that are due before the reader
reads come back concatenated in one ``read()`` (real hidraw returns one report per read). Records are
therefore spaced by at least ``min_gap_ms`` (default 1 ms) and readers should split by report length.
The script clock starts with the program umockdev-run starts, not when it opens the node: records due
before the program opens it are already queued then (hence ``start_delay_ms``). Unplug cannot be
scripted (use the fake backend).
"""

from __future__ import annotations

import json
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from firmware_sim.errors import SimInputError

HIDRAW_MAJOR = 240
HID_MAX_DESCRIPTOR_SIZE = 4096
FIXTURE_JSON = "fixture.json"
UMOCKDEV_FILE = "trackball.umockdev"


@dataclass(frozen=True)
class TimedReport:
    t: float  # seconds from the start of the script
    data: bytes


@dataclass(frozen=True)
class FixtureDevice:
    descriptor: bytes
    vendor_id: int
    product_id: int
    product: str = "Simulated Trackball"
    manufacturer: str = "firmware-sim"
    serial: str = ""
    interface: int = 0
    minor: int = 0
    reports: Sequence[TimedReport] = field(default_factory=tuple)

    @property
    def node(self) -> str:
        return f"/dev/hidraw{self.minor}"


def escape_script_bytes(data: bytes) -> bytes:
    """umockdev script escaping: a byte below 32 becomes ``^`` + chr(b + 64), ``^`` becomes ``^```."""
    out = bytearray()
    for b in data:
        if b == 0x5E:
            out += b"^`"
        elif b < 0x20:
            out += bytes((0x5E, b + 64))
        else:
            out.append(b)
    return bytes(out)


def script_delays_ms(times: Sequence[float], start_delay_ms: int, min_gap_ms: int) -> list[int]:
    """Per-record delays (ms since the previous record): absolute times rounded once (no drift),
    each at least ``min_gap_ms`` after the previous one."""
    delays: list[int] = []
    prev = 0
    for i, t in enumerate(times):
        at = start_delay_ms + round(t * 1000.0)
        if i > 0:
            at = max(at, prev + min_gap_ms)
        delays.append(at - prev)
        prev = at
    return delays


def _usb_path(index: int) -> str:
    return f"/devices/pci0000:00/0000:00:14.0/usb1/1-{index + 2}"


def _sysfs_blocks(dev: FixtureDevice, index: int) -> str:
    vid, pid = f"{dev.vendor_id:04x}", f"{dev.product_id:04x}"
    usb = _usb_path(index)
    port = f"1-{index + 2}"
    intf = f"{usb}/{port}:1.{dev.interface}"
    hid_name = f"0003:{vid.upper()}:{pid.upper()}.{index + 1:04X}"
    hid = f"{intf}/{hid_name}"
    node = f"hidraw{dev.minor}"
    full_name = " ".join(s for s in (dev.manufacturer, dev.product) if s)
    serial_attr = f"A: serial={dev.serial}\\n\n" if dev.serial else ""
    return (
        f"P: {hid}/hidraw/{node}\n"
        f"N: {node}\n"
        f"E: DEVNAME=/dev/{node}\n"
        f"E: MAJOR={HIDRAW_MAJOR}\n"
        f"E: MINOR={dev.minor}\n"
        "E: SUBSYSTEM=hidraw\n"
        f"A: dev={HIDRAW_MAJOR}:{dev.minor}\\n\n"
        f"L: device=../../../{hid_name}\n"
        "\n"
        f"P: {hid}\n"
        "E: DRIVER=hid-generic\n"
        f"E: HID_ID=0003:0000{vid.upper()}:0000{pid.upper()}\n"
        f"E: HID_NAME={full_name}\n"
        f"E: HID_PHYS=usb-0000:00:14.0-{index + 2}/input{dev.interface}\n"
        f"E: HID_UNIQ={dev.serial}\n"
        f"E: MODALIAS=hid:b0003g0001v0000{vid.upper()}p0000{pid.upper()}\n"
        "E: SUBSYSTEM=hid\n"
        f"H: report_descriptor={dev.descriptor.hex().upper()}\n"
        "\n"
        f"P: {intf}\n"
        "E: DEVTYPE=usb_interface\n"
        "E: DRIVER=usbhid\n"
        "E: SUBSYSTEM=usb\n"
        f"A: bInterfaceNumber={dev.interface:02x}\\n\n"
        "A: bInterfaceClass=03\\n\n"
        "A: bInterfaceSubClass=01\\n\n"
        "A: bInterfaceProtocol=02\\n\n"
        "\n"
        f"P: {usb}\n"
        f"N: bus/usb/001/{index + 2:03d}\n"
        f"E: DEVNAME=/dev/bus/usb/001/{index + 2:03d}\n"
        "E: DEVTYPE=usb_device\n"
        "E: DRIVER=usb\n"
        "E: SUBSYSTEM=usb\n"
        "E: BUSNUM=001\n"
        f"E: DEVNUM={index + 2:03d}\n"
        f"A: idVendor={vid}\\n\n"
        f"A: idProduct={pid}\\n\n"
        "A: bcdDevice=0100\\n\n"
        f"A: manufacturer={dev.manufacturer}\\n\n"
        f"A: product={dev.product}\\n\n"
        f"{serial_attr}"
        "A: busnum=1\\n\n"
        f"A: devnum={index + 2}\\n\n"
        "\n"
    )


def ioctl_text(dev: FixtureDevice) -> str:
    size = struct.pack("<I", len(dev.descriptor))
    body = size + dev.descriptor + bytes(HID_MAX_DESCRIPTOR_SIZE - len(dev.descriptor))
    return f"@DEV {dev.node}\nHIDIOCGRDESCSIZE 0 {size.hex().upper()}\nHIDIOCGRDESC 0 {body.hex().upper()}\n"


def script_bytes(dev: FixtureDevice, start_delay_ms: int, min_gap_ms: int) -> bytes:
    delays = script_delays_ms([r.t for r in dev.reports], start_delay_ms, min_gap_ms)
    out = bytearray(f"d 0 {dev.node}\n".encode())
    for delay, rep in zip(delays, dev.reports, strict=True):
        out += b"r %d " % delay + escape_script_bytes(rep.data) + b"\n"
    return bytes(out)


def write_fixture(
    out_dir: str | Path,
    devices: Sequence[FixtureDevice],
    start_delay_ms: int = 500,
    min_gap_ms: int = 1,
) -> Path:
    """Write the testbed files into ``out_dir`` (created); returns the path of ``fixture.json``."""
    if not devices:
        raise SimInputError("no devices for the fixture")
    minors = [d.minor for d in devices]
    if len(set(minors)) != len(minors):
        raise SimInputError(f"two devices share a hidraw node number: {sorted(minors)}")
    for d in devices:
        if len(d.descriptor) > HID_MAX_DESCRIPTOR_SIZE:
            raise SimInputError(f"{d.node}: descriptor of {len(d.descriptor)} bytes is above 4096")
        if not (0 <= d.vendor_id <= 0xFFFF and 0 <= d.product_id <= 0xFFFF):
            raise SimInputError(f"{d.node}: VID/PID outside 0..0xffff")
        for name, value in (("product", d.product), ("manufacturer", d.manufacturer), ("serial", d.serial)):
            if "\n" in value or "\\" in value:
                raise SimInputError(f"{d.node}: {name} {value!r} holds a newline or backslash")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / UMOCKDEV_FILE).write_text("".join(_sysfs_blocks(d, i) for i, d in enumerate(devices)))
    entries = []
    for d in devices:
        stem = f"hidraw{d.minor}"
        (out / f"{stem}.ioctl").write_text(ioctl_text(d))
        (out / f"{stem}.script").write_bytes(script_bytes(d, start_delay_ms, min_gap_ms))
        entries.append(
            {
                "node": d.node,
                "ioctl": f"{stem}.ioctl",
                "script": f"{stem}.script",
                "vendor_id": f"{d.vendor_id:04x}",
                "product_id": f"{d.product_id:04x}",
                "product": d.product,
                "reports": len(d.reports),
            }
        )
    manifest = out / FIXTURE_JSON
    manifest.write_text(
        json.dumps(
            {"umockdev": UMOCKDEV_FILE, "start_delay_ms": start_delay_ms, "devices": entries}, indent=2
        )
        + "\n"
    )
    return manifest


def umockdev_run_argv(fixture_dir: str | Path, command: Sequence[str]) -> list[str]:
    """The ``umockdev-run`` command line that runs ``command`` inside the fixture's testbed."""
    d = Path(fixture_dir)
    manifest = d / FIXTURE_JSON
    try:
        meta = json.loads(manifest.read_text())
        argv = ["umockdev-run", "-d", str(d / meta["umockdev"])]
        for dev in meta["devices"]:
            argv += ["-i", f"{dev['node']}={d / dev['ioctl']}", "-s", f"{dev['node']}={d / dev['script']}"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SimInputError(f"{manifest}: not a trackball fixture ({exc})") from None
    return [*argv, "--", *command]
