"""What a name may hold, said once: the wire's types, the key builder and the command line's
parsers all check with these (this module imports nothing, so the parsers, which run before
msgspec is loaded on a client's fast path, can use it too)."""

from __future__ import annotations

# A name of a thing in the robot's world (a location, a person, a task id, a request id):
# schemas.common.Name.  The characters of a character class, and the longest.
NAME_CHARS = r"A-Za-z0-9_.:\-"
NAME_MAX = 64
# "(?!\n)": Python's "$" also matches before a last newline, so "r1\n" passed for a name (and went into
# a key); the lookahead refuses it, and means the same in a JSON Schema's (ECMA) pattern, where "$"
# is the end alone.
NAME_PATTERN = rf"^[{NAME_CHARS}]+$(?!\n)"
# One chunk of a key (a robot's name, a peer's): a name without ':', and nothing Zenoh reads
# in a key ('/', '*', '$', '?', '#').
CHUNK_CHARS = r"A-Za-z0-9_.\-"
CHUNK_PATTERN = rf"^[{CHUNK_CHARS}]+$(?!\n)"
# The same, whole (re.fullmatch), with the length: what a parser checks a string with.
NAME_WHOLE = rf"[{NAME_CHARS}]{{1,{NAME_MAX}}}"
CHUNK_WHOLE = rf"[{CHUNK_CHARS}]{{1,{NAME_MAX}}}"
# The rules in words, for messages: "1 to 64 letters, digits or _.:-".
NAME_WORDS = f"1 to {NAME_MAX} letters, digits or _.:-"
CHUNK_WORDS = f"1 to {NAME_MAX} letters, digits or _ . -"
