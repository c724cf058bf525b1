"""Top-level record layout of an MCAP file: (offset, length incl. header, opcode) for each
record, by walking the opcode/length headers (no decoding). Shared by the flip and
truncation campaigns."""

import struct

MAGIC_LEN = 8
OPCODES = {
    0x01: "header", 0x02: "footer", 0x03: "schema", 0x04: "channel", 0x05: "message",
    0x06: "chunk", 0x07: "message_index", 0x08: "chunk_index", 0x09: "attachment",
    0x0A: "attachment_index", 0x0B: "statistics", 0x0C: "metadata",
    0x0D: "metadata_index", 0x0E: "summary_offset", 0x0F: "data_end",
}


def records(data: bytes):
    """[(offset, total length, kind)] of the top-level records of a valid file."""
    out, i = [], MAGIC_LEN
    while i + 9 <= len(data) - MAGIC_LEN:
        op = data[i]
        (n,) = struct.unpack_from("<Q", data, i + 1)
        out.append((i, 9 + n, OPCODES.get(op, f"0x{op:02x}")))
        i += 9 + n
    return out


def region(layout, offset: int):
    """The kind of record holding byte `offset` and that record's start ('magic' outside)."""
    for start, n, kind in layout:
        if start <= offset < start + n:
            return kind, start
    return "magic", None
