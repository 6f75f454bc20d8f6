"""hamlib's NET rotator protocol (``rotctld``): the command reader and the answers, byte for byte.

rotctld does not read lines: ``tests/rotctl_parse.c`` (``rotctl_parse``) reads its socket as a stream,
one character for the command (after an optional ``+`` and/or one punctuation character that asks for
the extended response protocol with that character as the separator), a long name after ``\\`` (letters,
digits and ``_``, up to 32; the character that ends it is consumed), then each argument with
``scanf("%127s")``: whitespace (newlines too) is skipped, a token ends at whitespace or after 127
characters. ``q`` or ``Q`` ends the session; ``#`` starts a comment to the end of the line; newlines
between commands are skipped. :class:`CommandReader` does the same, incrementally, on the bytes a
client sends (``feed``), so ``p p``, ``pp`` and ``P 10\\n20`` mean what they mean to rotctld.

Answers (:func:`answer`), as rotctld writes them: a command without output answers ``RPRT 0``; one with
output (``p``, ``_``, ``\\dump_state``) answers its values, one per line, and no ``RPRT`` on success;
an error is ``RPRT -N`` (hamlib's ``-RIG_E...`` code) after whatever was written. With the extended
protocol every answer starts with ``NAME: ARGS`` and ends with ``RPRT N``, values are labelled
(``Azimuth: 10.00``) and the separator ends each item (the closing ``RPRT`` line always ends with a
newline). The recorded answers of hamlib 4.5.4's rotctld are the tests' golden data.

Where this differs from rotctld, on purpose: an unknown command letter or long name answers
``RPRT -4`` (rotctld writes nothing to the client and a message to its own stderr, which leaves a client
waiting for an answer); whitespace and control characters where a command is expected are skipped
silently, as rotctld does in effect. A command of hamlib's table this rig does not offer (``R``, ``V``,
``w``, the locator commands, ...) has its arguments read as rotctld reads them and answers
``RPRT -11`` (``-RIG_ENAVAIL``, what hamlib answers for a function the backend lacks).

Pure: no sockets, no clock.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

__all__ = [
    "COMMANDS",
    "MAX_PENDING",
    "RIG_EINVAL",
    "RIG_EIO",
    "RIG_ENAVAIL",
    "RIG_ENIMPL",
    "RIG_ERJCTED",
    "CommandReader",
    "CommandSpec",
    "DumpState",
    "Overlong",
    "Quit",
    "Request",
    "answer",
    "answer_dump_state",
    "answer_error",
    "answer_info",
    "answer_ok",
    "answer_position",
]

#: hamlib's error codes (``enum rig_errcode_e``); an answer carries their negation (``RPRT -1``).
RIG_EINVAL = 1  #: invalid parameter: a bad value, or a position this rig cannot reach
RIG_ENIMPL = 4  #: function not implemented: an unknown command
RIG_EIO = 6  #: I/O error: no reading of the servos to report
RIG_ERJCTED = 9  #: command rejected: the lease is held elsewhere, or a fault holds the rig
RIG_ENAVAIL = 11  #: function not available: a command of hamlib's table this rig does not offer

#: The longest a command may stay unfinished in :class:`CommandReader` (bytes); rotctld itself would
#: wait for ever. Past it the reader reports :class:`Overlong` (the server closes the connection).
MAX_PENDING = 4096

_MAXNAMSIZ = 32  # a long name: at most this many characters (rotctl_parse.c MAXNAMSIZ)
_MAXARGSZ = 127  # an argument: at most this many characters (rotctl_parse.c MAXARGSZ)
_NEWLINES = "\n\r"
_SPACE = " \t\n\v\f\r"  # C isspace() in the "C" locale


@dataclass(frozen=True)
class CommandSpec:
    """One entry of rotctld's command table: its letter, its long name, how many arguments it reads
    (``line``: one argument, the rest of the line) and whether it writes output (``ARG_OUT``)."""

    letter: str
    name: str
    args: int = 0
    output: bool = False
    line: bool = False


#: rotctld's command table (``test_list`` of hamlib's tests/rotctl_parse.c), in its order. Letters
#: above 0x7F are single bytes on the wire (``\\dump_state`` is also the byte 0x8F).
COMMANDS: tuple[CommandSpec, ...] = (
    CommandSpec("P", "set_pos", 2),
    CommandSpec("p", "get_pos", 0, output=True),
    CommandSpec("K", "park"),
    CommandSpec("S", "stop"),
    CommandSpec("R", "reset", 1),
    CommandSpec("M", "move", 2),
    CommandSpec("V", "set_level", 2),
    CommandSpec("v", "get_level", 1, output=True),
    CommandSpec("U", "set_func", 2),
    CommandSpec("u", "get_func", 1, output=True),
    CommandSpec("X", "set_parm", 2),
    CommandSpec("x", "get_parm", 1, output=True),
    CommandSpec("C", "set_conf", 2),
    CommandSpec("\xad", "get_conf", 1, output=True),
    CommandSpec("_", "get_info", 0, output=True),
    CommandSpec("s", "get_status", 0, output=True),
    CommandSpec("w", "send_cmd", 1, output=True, line=True),
    CommandSpec("1", "dump_caps"),
    CommandSpec("3", "dump_conf"),
    CommandSpec("\x8f", "dump_state", 0, output=True),
    CommandSpec("L", "lonlat2loc", 3, output=True),
    CommandSpec("l", "loc2lonlat", 1, output=True),
    CommandSpec("D", "dms2dec", 4, output=True),
    CommandSpec("d", "dec2dms", 1, output=True),
    CommandSpec("E", "dmmm2dec", 3, output=True),
    CommandSpec("e", "dec2dmmm", 1, output=True),
    CommandSpec("B", "qrb", 4, output=True),
    CommandSpec("A", "a_sp2a_lp", 1, output=True),
    CommandSpec("a", "d_sp2d_lp", 1, output=True),
    CommandSpec("\x8c", "pause", 1),
)
_BY_LETTER = {c.letter: c for c in COMMANDS}
_BY_NAME = {c.name: c for c in COMMANDS}


@dataclass(frozen=True)
class Request:
    """One command as rotctld reads it.

    ``spec`` is its entry of :data:`COMMANDS` (``None``: a command rotctld does not know); ``written`` is
    how the client wrote the command (``P``, ``\\set_pos``, ``Z``, ``\\foo``); ``args`` the argument
    tokens as read; ``ext`` whether the extended response protocol was asked for and ``sep`` its
    separator (``\\n`` for ``+``, else the punctuation character; ``\\n`` without ``ext``)."""

    spec: CommandSpec | None
    written: str
    args: tuple[str, ...] = ()
    ext: bool = False
    sep: str = "\n"

    @property
    def name(self) -> str:
        """hamlib's long name of the command (``""`` when unknown)."""
        return self.spec.name if self.spec is not None else ""


@dataclass(frozen=True)
class Quit:
    """``q`` / ``Q``: the client ends the session (rotctld answers nothing and closes)."""


@dataclass(frozen=True)
class Overlong:
    """A command still unfinished after :data:`MAX_PENDING` bytes; the reader dropped it."""


Event = Request | Quit | Overlong


class _NeedMoreError(Exception):
    """More bytes are needed to finish the command (internal)."""


class CommandReader:
    """rotctld's command reader over a byte stream: :meth:`feed` the bytes as they arrive and get the
    commands they complete, in order (an unfinished command waits for more bytes). One per connection.
    Bytes are read as Latin-1 characters, as rotctld reads ``unsigned char``."""

    def __init__(self) -> None:
        self._buf = ""
        self._last_was_ret = True  # rotctl_parse's static last_was_ret starts at 1
        self._closed = False

    @property
    def pending(self) -> int:
        """How many bytes wait for the rest of a command."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[Event]:
        """The commands ``data`` completes (after ``Quit`` nothing more is read)."""
        if self._closed:
            return []
        self._buf += data.decode("latin-1")
        out: list[Event] = []
        while self._buf:
            try:
                event, used, last_was_ret = _read_one(self._buf, self._last_was_ret)
            except _NeedMoreError:
                if len(self._buf) > MAX_PENDING:
                    self._buf = ""
                    out.append(Overlong())
                break
            self._buf = self._buf[used:]
            self._last_was_ret = last_was_ret
            if event is not None:
                out.append(event)
                if isinstance(event, Quit):
                    self._closed = True
                    self._buf = ""
                    break
        return out


class _Cursor:
    def __init__(self, text: str) -> None:
        self.text = text
        self.pos = 0

    def char(self) -> str:
        if self.pos >= len(self.text):
            raise _NeedMoreError
        c = self.text[self.pos]
        self.pos += 1
        return c

    def token(self) -> str:
        """``scanf("%127s")``: skip whitespace, then up to 127 characters that are not whitespace; the
        whitespace after the token stays unread (it must have arrived unless 127 were read)."""
        while True:
            if self.pos >= len(self.text):
                raise _NeedMoreError
            if self.text[self.pos] not in _SPACE:
                break
            self.pos += 1
        start = self.pos
        while self.pos - start < _MAXARGSZ:
            if self.pos >= len(self.text):
                raise _NeedMoreError
            if self.text[self.pos] in _SPACE:
                break
            self.pos += 1
        return self.text[start : self.pos]

    def line(self) -> str:
        """``fgets(arg, 127)``: up to 126 characters or through the newline."""
        end = self.text.find("\n", self.pos, self.pos + _MAXARGSZ - 1)
        if end >= 0:
            stop = end + 1
        elif len(self.text) - self.pos >= _MAXARGSZ - 1:
            stop = self.pos + _MAXARGSZ - 1
        else:
            raise _NeedMoreError
        text = self.text[self.pos : stop]
        self.pos = stop
        return text

    def rest_of_line(self) -> str:
        """``send_cmd``'s argument: the rest of the line (when that is only the newline: the next line),
        cut at its newline, without one leading space."""
        text = self.line()
        if text.startswith("\n"):
            text = self.line()
        text = text.split("\n", 1)[0]
        return text[1:] if text.startswith(" ") else text


def _name_char(c: str) -> bool:
    return (c.isascii() and c.isalnum()) or c == "_"


def _ispunct(c: str) -> bool:
    return len(c) == 1 and 0x21 <= ord(c) <= 0x7E and not c.isalnum()


def _read_one(text: str, last_was_ret: bool) -> tuple[Event | None, int, bool]:
    """One call of rotctl_parse: (the event or None, characters consumed, last_was_ret after it)."""
    cur = _Cursor(text)
    ext, sep = False, "\n"
    name: str | None = None
    while True:
        c = cur.char()
        if c == "+":
            ext = True
            c = cur.char()
        if c not in "\\_#" and _ispunct(c):
            ext, sep = True, c
            c = cur.char()
        if c == "\\":
            chars = [cur.char()]
            while len(chars) <= _MAXNAMSIZ and _name_char(chars[-1]):
                chars.append(cur.char())
            name = "".join(chars[:-1])  # the character that ended the name is consumed
            break
        if c in _NEWLINES:
            if last_was_ret:
                return None, cur.pos, last_was_ret
            last_was_ret = True
            continue
        break
    last_was_ret = False
    if name is not None:
        spec = _BY_NAME.get(name)
        written = "\\" + name
    else:
        if c == "#":
            while c not in _NEWLINES:
                c = cur.char()
            return None, cur.pos, last_was_ret
        if c in "qQ":
            return Quit(), cur.pos, last_was_ret
        spec = _BY_LETTER.get(c)
        written = c
        if spec is None:
            printable = 0x21 <= ord(c) <= 0x7E
            event = Request(None, written, (), ext, sep) if printable else None
            return event, cur.pos, last_was_ret
    if spec is None:
        return Request(None, written, (), ext, sep), cur.pos, last_was_ret
    args: list[str] = []
    if spec.line:
        args.append(cur.rest_of_line())
    elif spec.args:
        args.append(cur.token())
        if not args[0].startswith("?"):
            args.extend(cur.token() for _ in range(spec.args - 1))
    return Request(spec, written, tuple(args), ext, sep), cur.pos, last_was_ret


# --- answers ---------------------------------------------------------------------------------------------


def answer(req: Request, items: Sequence[tuple[str, str]] = (), *, error: int = 0) -> bytes:
    """rotctld's answer to ``req``: ``items`` are its output values, each ``(plain, labelled)`` -- the
    text written normally and with the extended protocol; ``error`` a hamlib code (``RIG_EINVAL``...;
    0: success). An unknown command answers ``RPRT -4`` alone."""
    if req.spec is None:
        return b"RPRT -4\n"
    out: list[str] = []
    if req.ext:
        out.append(req.name + ":" + "".join(" " + a for a in req.args) + req.sep)
    if error:
        out.append(f"RPRT {-abs(error)}\n")
    else:
        out.extend((labelled if req.ext else plain) + req.sep for plain, labelled in items)
        if req.ext or not req.spec.output:
            out.append("RPRT 0\n")
    return "".join(out).encode("latin-1", "replace")


def answer_ok(req: Request) -> bytes:
    """Success without output (``RPRT 0``, after the header with the extended protocol)."""
    return answer(req)


def answer_error(req: Request, code: int) -> bytes:
    """``RPRT -code`` (after the header with the extended protocol)."""
    return answer(req, error=code)


def answer_position(req: Request, az_deg: float, el_deg: float) -> bytes:
    """``p``: azimuth and elevation with two decimals (``%.2f``), labelled ``Azimuth:`` and
    ``Elevation:`` with the extended protocol. An azimuth that would print as 360.00 prints 0.00."""
    az_text = f"{az_deg:.2f}"
    if az_text == "360.00":
        az_text = "0.00"
    el_text = f"{el_deg:.2f}"
    return answer(req, [(az_text, f"Azimuth: {az_text}"), (el_text, f"Elevation: {el_text}")])


def answer_info(req: Request, info: str) -> bytes:
    """``_``: one line of information (``Info:`` with the extended protocol)."""
    text = " ".join(info.split()) or "None"
    return answer(req, [(text, f"Info: {text}")])


@dataclass(frozen=True)
class DumpState:
    """What ``\\dump_state`` reports: the protocol version, the rotator model number, the azimuth and
    elevation ranges (deg), south_zero and the rotator type. ``rotctl -m 2`` (hamlib's NET rotctl
    backend, netrotctl.c) reads these and then refuses a ``P`` outside them before sending it."""

    min_el: float
    max_el: float
    min_az: float = -180.0
    max_az: float = 360.0
    model: int = 2  # ROT_MODEL_NETROTCTL; netrotctl reads and ignores the line
    protocol: int = 1  # ROTCTLD_PROT_VER
    south_zero: int = 0
    rot_type: str = "AzEl"


def answer_dump_state(req: Request, state: DumpState) -> bytes:
    """``\\dump_state`` as rotctld writes it (``%lf`` values; labelled with the extended protocol)."""
    items = [
        (f"{state.protocol}", f"rotctld Protocol Ver: {state.protocol}"),
        (f"{state.model}", f"Rotor Model: {state.model}"),
        (f"min_az={state.min_az:f}", f"Minimum Azimuth: {state.min_az:f}"),
        (f"max_az={state.max_az:f}", f"Maximum Azimuth: {state.max_az:f}"),
        (f"min_el={state.min_el:f}", f"Minimum Elevation: {state.min_el:f}"),
        (f"max_el={state.max_el:f}", f"Maximum Elevation: {state.max_el:f}"),
        (f"south_zero={state.south_zero}", f"South Zero: {state.south_zero}"),
        (f"rot_type={state.rot_type}", f"rot_type={state.rot_type}"),
        ("done", "done"),
    ]
    return answer(req, items)
