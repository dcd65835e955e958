"""Reading the TOML and JSON files acrocur is handed (bodies, curricula, terrains, run.toml, model
files), and checking the numbers in them.

Each way a file can be unreadable becomes one sentence naming it, raised as the caller's own
error class (``MorphologyError``, ``CurriculumError``, ...), which the CLI prints as one line:
missing, not readable, not UTF-8, not valid TOML or JSON, or holding an integer of more digits
than Python parses (``sys.get_int_max_str_digits()``: tomllib and json raise a bare ValueError).
"""

from __future__ import annotations

import json
import sys
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any


def read_toml(path: Path | str, error: type[Exception], what: str) -> dict[str, Any]:
    """The TOML document in ``path`` (``what`` it is, for the message: "body file")."""
    return _parse(Path(path), error, what, tomllib.loads, "TOML")


def read_json(path: Path | str, error: type[Exception], what: str) -> dict[str, Any]:
    """The JSON object in ``path``; anything but an object ``{...}`` is refused too."""
    doc = _parse(Path(path), error, what, json.loads, "JSON")
    if not isinstance(doc, dict):
        raise error(f"{path}: a {what} holds a JSON object {{...}}, not a {type(doc).__name__}")
    return doc


def _parse(path: Path, error: type[Exception], what: str, parse: Callable, fmt: str) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except UnicodeDecodeError as e:
        raise error(
            f"{path}: not UTF-8 text (byte {e.start} is {e.object[e.start]:#04x}); "
            f"a {what} must be saved as UTF-8"
        ) from None
    except OSError as e:
        raise error(f"{path}: cannot read the {what} ({e.strerror})") from None
    try:
        return parse(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as e:
        raise error(f"{path}: not valid {fmt} ({e})") from None
    except ValueError as e:  # an integer too long to parse; its message's advice is not ours
        raise error(f"{path}: a number in the {what} is too long to read ({_clause(e)})") from None


def _clause(e: Exception) -> str:
    return str(e).split(":")[0].split(";")[0]


# TOML's and Parquet's integers: a seed, a budget or a trial id above it cannot be written.
INT64_MAX = 2**63 - 1


def whole(value: Any) -> bool:
    """Whether ``value`` is a whole number as TOML and JSON give one (an int, not a bool)."""
    return isinstance(value, int) and not isinstance(value, bool)


def bounded(value: Any, most: float = sys.float_info.max) -> float | None:
    """``value`` as a float where it is a number (not a bool) within ±``most`` (finite); else
    None, as for NaN, ±inf and an integer too large for a float. (Compared before the
    conversion: Python compares an int of any size with a float exactly, where ``float()`` of
    it overflows.)"""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if -most <= value <= most else None


def shown(value: Any) -> str:
    """``value`` as an error message quotes it: a 400-digit integer by its length."""
    if whole(value) and abs(value) >= 10**16:
        return f"an integer of {len(str(abs(value)))} digits"
    return repr(value)
