"""Small pieces the ``marl-land`` command modules share: printing a result, argparse types."""

from __future__ import annotations

import argparse
import json

__all__ = ["positive_int", "print_result"]


def print_result(result: object, as_json: bool) -> None:
    """``result`` as indented JSON, or as ``key: value`` lines (one level of nesting indented)."""
    if as_json:
        print(json.dumps(result, indent=2))
        return
    if isinstance(result, dict):
        for key, value in result.items():
            if isinstance(value, dict):
                print(f"{key}:")
                for k, v in value.items():
                    print(f"  {k}: {v}")
            else:
                print(f"{key}: {value}")
    else:
        print(result)


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1 (argparse's one-line usage error otherwise)."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value
