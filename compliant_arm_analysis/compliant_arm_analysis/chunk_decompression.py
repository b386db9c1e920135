"""Chunk decompression on worker threads (zstd, lz4 and crc32 release the GIL), handed back in file order
with a bounded number of chunks held ahead of the decoder."""
from __future__ import annotations

import mmap
import zlib
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

from .mcap_records import ChunkRef

DECOMPRESS_THREADS = 2
CHUNKS_AHEAD = 4  # decompressed chunks held in memory ahead of decoding


def decompressed_in_order(path: Path, mm: mmap.mmap, refs: Sequence[ChunkRef], needed: Callable[[ChunkRef], bool],
                          prepare: Callable[[ChunkRef, bytes], Any] | None = None
                          ) -> Iterator[tuple[ChunkRef, Future | None]]:
    """(chunk, future or None when not needed) in file order, decompressing ahead. The future gives
    (uncompressed records or None, what is wrong, prepare(chunk, records) or None): `prepare` runs on the
    worker thread too, so decoding work that is safe there is done on both cores."""
    pending: deque[tuple[ChunkRef, Future | None]] = deque()
    with ThreadPoolExecutor(max_workers=DECOMPRESS_THREADS) as pool:
        for ref in refs:
            pending.append((ref, pool.submit(_decompress_and_prepare, path, mm, ref, prepare) if needed(ref) else None))
            if len(pending) > CHUNKS_AHEAD:
                yield pending.popleft()
        while pending:
            yield pending.popleft()


def _decompress_and_prepare(path: Path, mm: mmap.mmap, ref: ChunkRef, prepare: Callable[[ChunkRef, bytes], Any] | None
                            ) -> tuple[bytes | None, str, Any]:
    raw, problem = decompress_chunk(path, mm, ref)
    prepared = None
    if raw is not None and prepare is not None:
        try:
            prepared = prepare(ref, raw)
        except Exception:  # noqa: BLE001 - the reading thread decodes the chunk again and names what is wrong
            prepared = None
    return raw, problem, prepared


def decompress_chunk(path: Path, mm: mmap.mmap, ref: ChunkRef) -> tuple[bytes | None, str]:
    """(uncompressed records, '') or (None, what is wrong); safe to run on a worker thread."""
    comp = memoryview(mm)[ref.data_start:ref.data_start + ref.data_len]
    try:
        if ref.compression == "":
            raw = bytes(comp)
        elif ref.compression == "zstd":
            import zstandard
            raw = zstandard.ZstdDecompressor().decompress(comp, max_output_size=ref.uncompressed_size)
        elif ref.compression == "lz4":
            import lz4.frame
            raw = lz4.frame.decompress(bytes(comp))
        else:
            return None, f"unknown compression {ref.compression!r}"
    except Exception as exc:  # zstd / lz4 raise their own error types
        return None, f"{ref.compression} error: {exc}"
    finally:
        comp.release()
    if len(raw) != ref.uncompressed_size:
        return None, f"{len(raw)} bytes uncompressed, the chunk header says {ref.uncompressed_size}"
    if ref.crc and zlib.crc32(raw) != ref.crc:
        return None, "CRC mismatch"
    return raw, ""
