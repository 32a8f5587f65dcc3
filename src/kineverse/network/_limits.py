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
    #: seconds one batch may take to apply; a slower one is rolled back (each operation's
    #: own cost is bounded by the size limits, so this is checked when the batch is done)
    batch_seconds: float = 10.0
    #: request ids remembered for answering retries with the original result
    remembered_ids: int = 100_000
