"""JSON encoding and decoding of the service (orjson): request bodies, stored inputs and results, request hashes.

A job submission carries a damage file of tens of kilobytes; decoding it, hashing it for the idempotency key
and writing it to the database with the standard library's ``json`` cost the API several milliseconds of CPU
per request under its one GIL. orjson does the same work about five times faster.

Differences from ``json`` that reach a client: ``NaN`` and ``Infinity`` literals are not JSON (RFC 8259)
and are refused as a decode error (a 422 problem naming the position) instead of reaching validation, and
so is nesting deeper than 1024 levels; an integer beyond 64 bits is read as the nearest float.
"""

from __future__ import annotations

import json
from typing import Any

import orjson

JSONDecodeError = orjson.JSONDecodeError
"""Raised by :func:`loads` (a subclass of :class:`json.JSONDecodeError`, with ``msg``, ``doc`` and ``pos``)."""


def loads(data: bytes | str) -> Any:
    """Decode a JSON document (a request body)."""
    return orjson.loads(data)


class Encoded(str):
    """JSON text encoded already: :func:`dumps` returns it as it is (a JSON column's value written once)."""

    __slots__ = ()


def dumps(obj: Any) -> str:
    """Encode ``obj`` as compact JSON text (dict keys other than strings are written as strings).

    An :class:`Encoded` is returned unchanged: it is JSON text already.
    """
    if type(obj) is Encoded:
        return obj
    return orjson.dumps(obj, option=orjson.OPT_NON_STR_KEYS).decode()


def canonical(obj: Any) -> bytes:
    """Encode ``obj`` canonically (sorted keys, compact): equal documents give equal bytes (request hashes)."""
    return orjson.dumps(obj, option=orjson.OPT_SORT_KEYS | orjson.OPT_NON_STR_KEYS)


def loads_stored(text: str | bytes) -> Any:
    """Decode a JSON column; text the standard library wrote with ``NaN`` or ``Infinity`` still reads back."""
    try:
        return orjson.loads(text)
    except orjson.JSONDecodeError:
        return json.loads(text)
