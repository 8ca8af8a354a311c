"""Reading the project's YAML files (parameter files, scenarios, sweep specs) with one-line errors."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


def read_yaml(path: Path | str, what: str, error: type[ValueError] = ValueError) -> Any:
    """The YAML document in ``path``; ``what`` names the file in errors (``"scenario file"``).

    Raises
    ------
    error
        One line when the file cannot be read (or is no regular file), is not UTF-8 text or is not valid YAML (with the
        line and column of the problem where YAML gives them).
    """
    path = Path(path)
    if path.exists() and not path.is_file():  # a directory, a FIFO (reading one waits for a writer forever), a device
        raise error(f"cannot read {what} {path}: not a regular file")
    try:
        return yaml.safe_load(path.read_text())
    except OSError as exc:
        raise error(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise error(f"{what} {path} is not a text (UTF-8) file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        raise error(f"{what} {path} is not valid YAML{at}: {getattr(exc, 'problem', None) or type(exc).__name__}") from None
