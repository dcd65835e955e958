"""One JSON document on stdout, for every command's ``--json`` (and ``sql --format json``)."""

from __future__ import annotations

import datetime as dt
import decimal
import json
import math
import uuid

import click


def emit_json(doc) -> None:
    click.echo(json.dumps(_finite(doc), indent=1, allow_nan=False, default=_jsonable))


def _finite(x):
    """JSON has no NaN: a measure that is NaN (R(s) of a recovery that fell before it caught a
    gait) is written as null, in replays, SQL rows and every other document."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    return x


def _jsonable(x):
    """What SQL results hold beside JSON's own types: times as ISO 8601 text, intervals in
    seconds, decimals as numbers, UUIDs as text, blobs as hex."""
    if hasattr(x, "item"):
        return x.item()
    if isinstance(x, dt.datetime | dt.date | dt.time):
        return x.isoformat()
    if isinstance(x, dt.timedelta):
        return x.total_seconds()
    if isinstance(x, decimal.Decimal):
        return float(x) if x.is_finite() else None
    if isinstance(x, uuid.UUID):
        return str(x)
    if isinstance(x, bytes | bytearray | memoryview):
        return bytes(x).hex()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")
