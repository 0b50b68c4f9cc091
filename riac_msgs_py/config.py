"""Typed configs whose parameters are each declared once (pure).

A config is a frozen dataclass derived from :class:`Config`; each of its fields is a
:func:`setting`, which holds the parameter's key, kind, range, choices, description and default.
From these one declaration come both the node's :class:`~riac_msgs_py.parameters.Schema` (file
validation, the ROS parameter descriptors of :mod:`riac_msgs_py.ros_parameters`) and the typed
value of the field::

    @dataclass(frozen=True)
    class LoopConfig(SampleRateSetting):
        NODE: ClassVar[str] = 'loop'
        gain: float = setting('gain', 1.0, 'loop gain', low=0.0)
        mode: Mode = setting('mode', Mode.FAST, 'how the loop runs', choices=Mode)

``LoopConfig.from_parameters(parameter_set)`` validates the node's section (the shared ``/**`` keys
included), ``LoopConfig.from_values(values)`` takes dotted keys to plain or sourced values, missing
keys taking their defaults (``LoopConfig.from_values({})`` is the defaults), and every config
checks its cross-field constraints in :meth:`Config.check`, raising a
:class:`~riac_msgs_py.errors.ParameterError` that names the file the value came from
(:data:`DEFAULT_SOURCE` when no file and no caller set it, :data:`VALUES_SOURCE` when the caller
passed a plain value).

The ``sample_rate`` of a run is declared once, in :class:`SampleRateSetting`, which every block
that steps at the run's rate derives from; it is read only from the shared ``/**`` section, so the
blocks of one run cannot disagree on it.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from enum import StrEnum
from pathlib import Path
from typing import Any, ClassVar, Self

from riac_msgs_py.errors import ParameterError
from riac_msgs_py.parameters import (
    DEFAULT_SOURCE,
    VALUES_SOURCE,
    Param,
    ParameterSet,
    Schema,
    Sourced,
    node_values,
    validated,
)

_SETTING = 'riac_setting'

_SCHEMAS: dict[tuple[type, str], Schema] = {}


@dataclass(frozen=True)
class Setting:
    """What a config field declares: its parameter, the enum of its choices, whether it is a path.

    Attributes
    ----------
    param : Param
    enum : type of StrEnum or None
        The typed value is a member of it.
    relative_path : bool
        A relative path read from a file is taken relative to that file's directory.
    """

    param: Param
    enum: type[StrEnum] | None = None
    relative_path: bool = False


def setting(
    key: str,
    default: Any,
    description: str,
    *,
    kind: str | None = None,
    low: float | None = None,
    high: float | None = None,
    choices: type[StrEnum] | tuple[str, ...] | None = None,
    min_length: int = 0,
    read_only: bool = True,
    shared: bool = False,
    relative_path: bool = False,
) -> Any:
    """Declare one parameter as a dataclass field of a :class:`Config`.

    Parameters
    ----------
    key : str
        Dotted name, e.g. ``'plant.numerator'``.
    default : object
        The value when no file sets it; a member of ``choices`` when they are given. Its type
        gives the kind (float: ``double``, int: ``integer``, bool, str, a tuple of floats or of
        strings) unless ``kind`` says it.
    description : str
        What the value means, with its unit.
    kind : str, optional
        One of :data:`~riac_msgs_py.parameters.KINDS`; needed for an empty tuple default.
    low, high, min_length, read_only
        As :class:`~riac_msgs_py.parameters.Param`.
    choices : StrEnum type or tuple of str, optional
        The allowed values; with an enum the typed field holds its member.
    shared : bool
        The key belongs to the whole run: only the ``/**`` section may set it.
    relative_path : bool
        A relative path from a file is resolved against that file's directory.
    """
    enum: type[StrEnum] | None = None
    allowed: tuple[str, ...] | None = None
    if isinstance(choices, tuple):
        allowed = choices
    elif choices is not None:
        enum, allowed = choices, tuple(member.value for member in choices)
        if not isinstance(default, enum):
            raise TypeError(f'setting {key}: default {default!r} is not a {enum.__name__}')
    param = Param(
        key,
        kind or _kind_of(key, default),
        default.value if isinstance(default, StrEnum) else default,
        description,
        low=low,
        high=high,
        choices=allowed,
        min_length=min_length,
        read_only=read_only,
        shared=shared,
    )
    return field(default=default, metadata={_SETTING: Setting(param, enum, relative_path)})


def _kind_of(key: str, default: Any) -> str:
    if isinstance(default, bool):
        return 'bool'
    if isinstance(default, int):
        return 'integer'
    if isinstance(default, float):
        return 'double'
    if isinstance(default, str):
        return 'string'
    if isinstance(default, tuple) and default:
        return 'string_array' if all(isinstance(v, str) for v in default) else 'double_array'
    raise TypeError(f'setting {key}: give the kind of default {default!r}')


@dataclass(frozen=True)
class Config:
    """Base of every typed config: the schema and the builders come from its :func:`setting` fields.

    Attributes
    ----------
    NODE : str
        The node (parameter file section) whose settings these are, unless built with ``node=``.
    sources : mapping of str to str
        Key -> the file (or place) its value came from; missing: :data:`DEFAULT_SOURCE`.
    node : str
        The section it was read from ('' for :attr:`NODE`).
    """

    NODE: ClassVar[str] = ''

    #: False for a block that shares its node's section with other blocks (its own keys are
    #: taken from the section, the others left to the section's owner); True: unknown keys are refused.
    OWNS_SECTION: ClassVar[bool] = True

    sources: Mapping[str, str] = field(default_factory=dict, compare=False, repr=False, kw_only=True)
    node: str = field(default='', compare=False, repr=False, kw_only=True)

    @classmethod
    def settings(cls) -> dict[str, tuple[str, Setting]]:
        """Key -> (field name, its :class:`Setting`), in declaration order (base classes first)."""
        return {
            f.metadata[_SETTING].param.key: (f.name, f.metadata[_SETTING])
            for f in fields(cls)
            if _SETTING in f.metadata
        }

    @classmethod
    def schema(cls, node: str | None = None) -> Schema:
        """The schema of these settings for ``node`` (default :attr:`NODE`), built once per node."""
        name = node or cls.NODE
        schema = _SCHEMAS.get((cls, name))
        if schema is None:
            schema = _SCHEMAS[cls, name] = Schema(name, tuple(s.param for _, s in cls.settings().values()))
        return schema

    @classmethod
    def section_schema(cls, node: str) -> Schema:
        """Every key the section of ``node`` may hold, when these settings own it: their own, and
        (a subclass adds them) those of the blocks that share the section."""
        return cls.schema(node)

    @classmethod
    def declared_params(cls) -> tuple[Param, ...]:
        """The parameters this class declares itself (not those of its bases)."""
        own = inspect.get_annotations(cls)
        return tuple(s.param for name, s in cls.settings().values() if name in own)

    @classmethod
    def from_parameters(cls, parameter_set: ParameterSet, *, node: str | None = None) -> Self:
        """From loaded parameter files: the section of ``node`` (default :attr:`NODE`) over ``/**``.

        Raises
        ------
        ParameterError
            Naming the file, key and value of the first bad parameter (an unknown key of the
            node's own section too, when the config owns the section).
        """
        name = node or cls.NODE
        schema = cls.schema(name)
        given = node_values(parameter_set, name)
        if cls.OWNS_SECTION:
            section = validated(parameter_set, cls.section_schema(name))
            values = {param.key: section[param.key] for param in schema.params}
        else:
            keys = {param.key for param in schema.params}
            values = schema.validate({key: sourced for key, sourced in given.items() if key in keys})
        for key, (_, declared) in cls.settings().items():
            path = values[key]
            if declared.relative_path and path and key in given and not Path(path).is_absolute():
                values[key] = str(Path(given[key].source).parent / path)
        return cls._typed(values, {key: given[key].source for key in values if key in given}, name)

    @classmethod
    def from_values(cls, values: Mapping[str, Any], *, node: str | None = None) -> Self:
        """From dotted keys to values, plain or :class:`~riac_msgs_py.parameters.Sourced`.

        Missing keys take their defaults (``from_values({})`` is the defaults), every key of the
        schema is checked again, and keys the schema does not know (another block's, a node's
        runtime parameters) are left out.

        Raises
        ------
        ParameterError
            Naming the source of the first bad value.
        """
        name = node or cls.NODE
        schema = cls.schema(name)
        keys = {param.key for param in schema.params}
        own = {
            key: value if isinstance(value, Sourced) else Sourced(value, VALUES_SOURCE)
            for key, value in values.items()
            if key in keys
        }
        return cls._typed(schema.validate(own), {key: sourced.source for key, sourced in own.items()}, name)

    @classmethod
    def _typed(cls, values: Mapping[str, Any], sources: Mapping[str, str], node: str) -> Self:
        typed = {
            name: declared.enum(values[key]) if declared.enum is not None else values[key]
            for key, (name, declared) in cls.settings().items()
        }
        config = cls(**typed, sources=dict(sources), node='' if node == cls.NODE else node)
        config.check()
        return config

    def check(self) -> None:
        """Check what one parameter's range cannot say (the override's hook); raise :meth:`error`."""

    @property
    def node_name(self) -> str:
        """The section these settings were read from."""
        return self.node or self.NODE

    def source(self, key: str) -> str:
        """The file a key's value came from (:data:`DEFAULT_SOURCE` when nothing set it)."""
        return self.sources.get(key, DEFAULT_SOURCE)

    def value(self, key: str) -> Any:
        """The typed value of ``key``."""
        return getattr(self, self.settings()[key][0])

    def values(self) -> dict[str, Any]:
        """Every key with its value as a file would write it (enum members as their strings)."""
        return {key: _plain(getattr(self, name)) for key, (name, _) in self.settings().items()}

    def error(self, key: str, expected: str, reason: str = '') -> ParameterError:
        """A :class:`ParameterError` for ``key``, naming its source, this node, its value and ``expected``."""
        return ParameterError(self.source(key), self.node_name, key, _plain(self.value(key)), expected, reason)


def _plain(value: Any) -> Any:
    return value.value if isinstance(value, StrEnum) else value


@dataclass(frozen=True)
class SampleRateSetting(Config):
    """The run's step rate, shared by every block (the ``/**`` key ``sample_rate``)."""

    sample_rate: float = setting(
        'sample_rate',
        1024.0,
        'step rate of the whole run, Hz (shared: set it in the /** section)',
        low=1.0,
        shared=True,
    )

    @property
    def sample_period(self) -> float:
        """1 / sample_rate, s."""
        return 1.0 / self.sample_rate


@dataclass(frozen=True)
class SeedSetting(Config):
    """The seed of a block's random streams (usually the ``/**`` key ``seed``: each block draws its own stream)."""

    seed: int = setting('seed', 0, 'seed of the random streams (each block draws its own stream of it)', low=0)
