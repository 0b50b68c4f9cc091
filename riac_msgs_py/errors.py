"""Exceptions shared by every riac package."""

from __future__ import annotations

from typing import Any

import yaml


class RiacError(Exception):
    """Base of every error riac raises on purpose."""


class ParameterError(RiacError, ValueError):
    """A parameter value that riac refuses, with where it came from and what is allowed."""

    def __init__(self, source: str, node: str, key: str, value: Any, expected: str, reason: str = '') -> None:
        self.source = source
        self.node = node
        self.key = key
        self.value = value
        self.expected = expected
        self.reason = reason
        because = f' ({reason})' if reason else ''
        super().__init__(f'{source}: {node}.{key} = {value!r}{because}: expected {expected}')


class ParameterFileError(ParameterError):
    """A parameter file that cannot be read as parameters: its size, encoding, YAML, or layout."""

    def __init__(self, source: str, where: str, value: Any, expected: str, reason: str = '') -> None:
        super().__init__(source, '-', where, value, expected, reason)
        shown = '' if value == '-' else f' = {value}'
        because = f' ({reason})' if reason else ''
        self.args = (f'{source}: {where}{shown}{because}: expected {expected}',)


class DesignError(RiacError, ValueError):
    """A controller design that cannot be made from the given plant and loop shape.

    Raised naming the key to change (``plant.numerator: ...``); :meth:`located` names as well the
    file that set it, the node's section and the value, as a :class:`ParameterError` does.
    """

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        self.message = message
        #: The file that set the key, once :meth:`located`.
        self.source: str | None = None
        super().__init__(f'{key}: {message}')

    def located(self, source: str, node: str, value: Any) -> DesignError:
        """This error, its text naming ``source`` (the file that set the key), ``node`` and ``value``."""
        error = DesignError(self.key, self.message)
        error.source = source
        shown = list(value) if isinstance(value, tuple) else value  # as the YAML list it was written as
        error.args = (f'{source}: {node}.{self.key} = {shown!r}: {self.message}',)
        return error


def yaml_error_parts(exc: yaml.YAMLError) -> tuple[str, str]:
    """Where a YAML error is (``line L, column C``, or ``the document``) and what it is, each on one line.

    The problem of a marked error is given with the construct it was in and where that began
    (``expected ',' or '}', but got ':'; while parsing a flow mapping at line 3``).
    """
    if isinstance(exc, yaml.MarkedYAMLError) and exc.problem_mark is not None:
        mark, begun = exc.problem_mark, exc.context_mark
        context = f'; {exc.context} at line {begun.line + 1}' if exc.context and begun is not None else ''
        return f'line {mark.line + 1}, column {mark.column + 1}', f'{exc.problem}{context}'
    return 'the document', ' '.join(str(exc).split())
