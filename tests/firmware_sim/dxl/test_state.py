"""EepromStore: the --state file keeps each servo's EEPROM area across runs; bad files are one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from firmware_sim.dxl.bus import Bus
from firmware_sim.dxl.servo import Servo
from firmware_sim.dxl.state import FORMAT, EepromStore
from firmware_sim.errors import SimInputError

MODELS = {1: "XL430-W250", 2: "XM430-W350"}
A_ID, A_RETURN_DELAY, A_HOMING_OFFSET = 7, 9, 20


def fresh() -> dict[int, Servo]:
    bus = Bus.create([1, 2], "XL430-W250", models_of={2: "XM430-W350"})
    servos = [s for s in bus.all_servos if isinstance(s, Servo)]
    return dict(zip([1, 2], servos, strict=True))


def test_a_missing_file_is_factory_state_and_nothing_is_written_until_a_change(tmp_path: Path) -> None:
    path = tmp_path / "state.json"
    store = EepromStore(path, MODELS)
    servos = fresh()
    assert store.load_into(servos) == 0
    assert store.save_if_changed(servos) is False
    assert not path.exists()


def test_changed_eeprom_is_written_and_loaded_into_the_next_run(tmp_path: Path) -> None:
    path = tmp_path / "state.json"
    servos = fresh()
    store = EepromStore(path, MODELS)
    store.load_into(servos)
    assert servos[1].write(A_RETURN_DELAY, b"\x00", 0.0) == 0
    assert servos[2].write(A_HOMING_OFFSET, (-1000).to_bytes(4, "little", signed=True), 0.0) == 0
    assert servos[2].write(A_ID, b"\x07", 0.0) == 0  # the host renumbers servo 2
    assert store.save_if_changed(servos) is True
    assert store.save_if_changed(servos) is False  # unchanged since
    assert sorted(p.name for p in tmp_path.iterdir()) == ["state.json"]  # no temporary left behind

    doc = json.loads(path.read_text())
    assert doc["format"] == FORMAT and doc["version"] == 1
    assert doc["servos"]["1"] == {"model": "XL430-W250", "eeprom": servos[1].eeprom_bytes().hex()}
    assert doc["servos"]["2"]["model"] == "XM430-W350"

    again = fresh()
    assert EepromStore(path, MODELS).load_into(again) == 2
    assert again[1].eeprom_bytes() == servos[1].eeprom_bytes()
    assert again[2].eeprom_bytes() == servos[2].eeprom_bytes()
    assert again[1].value("Return Delay Time") == 0
    assert again[2].id == 7
    assert again[2].value("Homing Offset") == -1000


def test_entries_of_servos_not_on_this_bus_are_kept(tmp_path: Path) -> None:
    path = tmp_path / "state.json"
    servos = fresh()
    EepromStore(path, MODELS)._write({slot: s.eeprom_bytes() for slot, s in servos.items()})
    only_one = {1: servos[1]}
    store = EepromStore(path, {1: "XL430-W250"})
    store.load_into(only_one)
    servos[1].write(A_RETURN_DELAY, b"\x10", 0.0)
    assert store.save_if_changed(only_one) is True
    doc = json.loads(path.read_text())
    assert sorted(doc["servos"]) == ["1", "2"]
    assert doc["servos"]["2"]["eeprom"] == servos[2].eeprom_bytes().hex()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "{nope",
            "{path}:1: not JSON: Expecting property name enclosed in double quotes: line 1 column 2 (char 1)",
        ),
        ('{"format": "other"}', "{path}: format: not a firmware-sim-dxl-eeprom file"),
        (
            '{"format": "firmware-sim-dxl-eeprom", "version": 9}',
            "{path}: version: 9 is not supported (want 1)",
        ),
        (
            '{"format": "firmware-sim-dxl-eeprom", "version": 1, "servos": []}',
            "{path}: servos: must be an object",
        ),
        (
            '{"format": "firmware-sim-dxl-eeprom", "version": 1, "servos": {"x": {}}}',
            "{path}: servos.x: key must be a servo id",
        ),
        (
            '{"format": "firmware-sim-dxl-eeprom", "version": 1, "servos": {"1": {"model": "XM430-W350"}}}',
            "{path}: servos.1.model: 'XM430-W350' in the file but servo 1 is 'XL430-W250'",
        ),
        (
            '{"format": "firmware-sim-dxl-eeprom", "version": 1, "servos": '
            '{"1": {"model": "XL430-W250", "eeprom": "zz"}}}',
            "{path}: servos.1.eeprom: not hex text",
        ),
        (
            '{"format": "firmware-sim-dxl-eeprom", "version": 1, "servos": '
            '{"1": {"model": "XL430-W250", "eeprom": "0102"}}}',
            "{path}: servos.1.eeprom: EEPROM image is 2 bytes, expected 64",
        ),
    ],
)
def test_bad_state_files_are_one_line_errors(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "state.json"
    path.write_text(text)
    servos = fresh()
    before = {slot: s.eeprom_bytes() for slot, s in servos.items()}
    with pytest.raises(SimInputError) as err:
        EepromStore(path, MODELS).load_into(servos)
    assert str(err.value) == message.format(path=path)
    assert {slot: s.eeprom_bytes() for slot, s in servos.items()} == before


def test_a_state_file_in_a_missing_directory_is_a_one_line_error(tmp_path: Path) -> None:
    path = tmp_path / "nope" / "state.json"
    with pytest.raises(SimInputError) as err:
        EepromStore(path, MODELS).load_into(fresh())
    assert str(err.value) == f"{path}: directory {path.parent} does not exist"


def test_the_exit_save_makes_an_earlier_quick_write_durable(tmp_path: Path) -> None:
    path = tmp_path / "state.json"
    servos = fresh()
    store = EepromStore(path, MODELS)
    store.load_into(servos)
    servos[1].write(A_RETURN_DELAY, b"\x01", 0.0)
    assert store.save_if_changed(servos) is True  # in the loop: no fsync
    assert store._unsynced
    assert store.save_if_changed(servos, durable=True) is False  # on exit: nothing new, fsync'ed
    assert not store._unsynced
    assert EepromStore(path, MODELS).read()[1] == servos[1].eeprom_bytes()
