"""Argument types of the ``nvc-pin`` command line (numbers in their valid range) and the check of
its output files, both applied when the command line is read, before anything runs.

Each raises :class:`argparse.ArgumentTypeError`, which becomes one line naming the option, what
was given and what is valid (``nvc-pin: error: argument --trials: '0' is invalid; expected an
integer >= 1``), exit status 2. The output files are the options :data:`OUTPUT_OPTIONS` of any
command (``--json``, ``--plot``, ``--html``): :func:`nvc_pin.cli.main.main` checks them with
:func:`output_file` after parsing, for every subcommand.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable

#: the options (``dest``) that name a file a command writes
OUTPUT_OPTIONS = ("json", "plot", "html")


def finite_float(text: str) -> float:
    """A finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; expected a finite number")
    return value


def positive_float(text: str) -> float:
    """A finite number ``> 0``."""
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; expected a number > 0")
    return value


def nonnegative_float(text: str) -> float:
    """A finite number ``>= 0`` (a standard deviation)."""
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; expected a number >= 0")
    return value


def positive_floats(text: str) -> list[float]:
    """Comma-separated finite numbers ``> 0``, at least one (``"1,2,5"``)."""
    parts = [t.strip() for t in text.split(",") if t.strip()]
    if not parts:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; expected comma-separated numbers > 0")
    try:
        return [positive_float(t) for t in parts]
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; expected comma-separated numbers > 0") from None


def count(minimum: int) -> Callable[[str], int]:
    """A parser of whole numbers ``>= minimum`` (trials, workers, grid points, seeds)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer; expected an integer >= {minimum}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{text!r} is invalid; expected an integer >= {minimum}")
        return value

    parse.__name__ = f"integer >= {minimum}"
    return parse


def output_file(text: str) -> str:
    """A path this process can write a file to, checked before anything runs and without leaving a
    file behind: an existing file must be writable and not a directory; a new one's directory is
    made when missing (as ``mkdir -p``) and must accept the file (created and removed again).
    Returns ``text`` unchanged.
    """
    if not text:
        raise argparse.ArgumentTypeError("'' is invalid; expected a file path")
    if os.path.isdir(text):
        raise argparse.ArgumentTypeError(f"cannot write {text!r}: it is a directory; expected a file path")
    if os.path.exists(text):
        if not os.access(text, os.W_OK):
            raise argparse.ArgumentTypeError(f"cannot write {text!r}: permission denied; expected a writable file")
        return text
    _make_folder(text, os.path.dirname(os.path.abspath(text)))
    try:
        with open(text, "x"):
            pass
    except FileExistsError:  # made by another process since: it exists now
        return output_file(text)
    except OSError as exc:
        raise argparse.ArgumentTypeError(
            f"cannot write {text!r}: {exc.strerror}; expected a file in a writable directory"
        ) from None
    os.remove(text)
    return text


def _make_folder(text: str, folder: str) -> None:
    """The directory ``folder`` of the output ``text``, made with its missing parents."""
    if os.path.isdir(folder):
        return
    base = folder
    while not os.path.exists(base):
        base = os.path.dirname(base)
    if not os.path.isdir(base):
        raise argparse.ArgumentTypeError(
            f"cannot write {text!r}: {base!r} is not a directory; expected a file in a directory"
        )
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        raise argparse.ArgumentTypeError(
            f"cannot write {text!r}: cannot make directory {folder!r}: {exc.strerror}; expected a file in a "
            "directory that exists or can be made"
        ) from None


def add_file_options(
    parser: argparse.ArgumentParser,
    json_help: str = "write the results (JSON) here",
    plot_help: str | None = "write the figure (PNG) here",
) -> None:
    """``--json FILE`` and (unless ``plot_help`` is ``None``) ``--plot FILE`` (checked by :func:`output_file`)."""
    parser.add_argument("--json", metavar="FILE", help=json_help)
    if plot_help is not None:
        parser.add_argument("--plot", metavar="FILE", help=plot_help)
