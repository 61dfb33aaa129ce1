from typing import Any as Buffer  # any object with the buffer protocol (collections.abc.Buffer from 3.12)

def walk(body: Buffer, ascii: bool, at: int, n: int, layout: bytes, big_endian: bool, starts: Buffer,
         lengths: Buffer) -> tuple[int, int]: ...
