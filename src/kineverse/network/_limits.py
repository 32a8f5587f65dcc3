"""What one request may cost the server; a request over a limit is answered with a
:class:`~kineverse.errors.LimitError` naming it (``error.limit`` in the reply)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Limits"]


@dataclass(frozen=True)
class Limits:
    """Server-side limits (the message size, 16 MiB, and 64-bit integers in messages are
    part of the protocol; the sizes of numbers, arrays and expressions an operation may
    produce are the model layer's)."""

    #: changes in one batch
    batch_changes: int = 100_000
    #: seconds one batch may take to apply; a slower one is rolled back. Checked between
    #: the batch's operations (Python cannot interrupt one that runs) and once more when
    #: it is done: a batch holds the write lock at most this long plus its slowest single
    #: operation (whose cost the size limits bound) plus the bookkeeping after its last
    #: operation (linear in the batch; see docs/protocol.md)
    batch_seconds: float = 10.0
    #: request ids remembered for answering retries with the original result
    remembered_ids: int = 100_000
    #: characters of the remembered results (a reply lists the paths its batch changed:
    #: the oldest ids are forgotten first when their replies exceed this)
    remembered_chars: int = 64 * 1024 * 1024
