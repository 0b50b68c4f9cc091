"""Parameter files and schemas: one typed, validated home for every tunable value.

A parameter file is ROS 2 parameter YAML::

    riac_controller:
      ros__parameters:
        sample_rate: 1024.0
        plant:
          numerator: [1.0e9]

Nested mappings are flattened to dotted names (``plant.numerator``), exactly as
``ros2 run ... --ros-args --params-file`` does.  Several files may be given;
a later file overrides an earlier one key by key, and every value remembers the
file it came from so that an error can name it.

This module imports no rclpy: the cores and the offline engine use it, and the
ROS nodes declare the same schema as ROS parameters (``riac_msgs_py.ros_parameters``).
"""

from __future__ import annotations

import copy
import difflib
import math
import re
from collections.abc import Collection, Hashable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from riac_msgs_py.errors import ParameterError, ParameterFileError, yaml_error_parts
from riac_msgs_py.status import PARAMETER_SECTIONS

#: The kinds a parameter may have; names follow ROS 2 parameter types.
KINDS = ('double', 'integer', 'bool', 'string', 'double_array', 'string_array')

#: The section every node reads before its own (rcl's wildcard node name).
WILDCARD = '/**'

#: The source of a value that no file and no caller set: the declaration's default.
DEFAULT_SOURCE = 'default'

#: The source of a plain value that code passed, not read from a file.
VALUES_SOURCE = '<values>'


#: The largest parameter file read, bytes (riac's own are a few kB).
MAX_FILE_BYTES = 1 << 20

#: The most YAML nodes a file may stand for once its aliases are expanded.
MAX_EXPANDED_NODES = 100_000

#: The deepest nesting of mappings and lists in a parameter file.
MAX_DEPTH = 32

#: Documents already read, by (path, size, mtime, inode): a study reads its setup's files once per run.
_DOCUMENTS: dict[tuple[str, int, int, int], Any] = {}
#: At most this many documents are kept.
_DOCUMENTS_KEPT = 64


#: The range of a ROS 2 integer parameter (int64).
INT64_MIN, INT64_MAX = -(2**63), 2**63 - 1


class _ParameterLoader(yaml.SafeLoader):
    """PyYAML's safe loader, reading numbers as ROS 2 does.

    PyYAML follows YAML 1.1, where ``1.0e9`` and ``1e9`` (no sign in the exponent) are strings;
    ROS 2's parameter parser reads them as doubles. So does this loader. A key given twice in one
    mapping is refused (YAML requires keys to be unique; PyYAML would keep the last silently).
    """

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, yaml.Node] = {}
        for key_node, _value_node in node.value:
            key = self.construct_object(key_node, deep=deep)
            if isinstance(key, Hashable) and key in seen:
                first = seen[key].start_mark.line + 1
                raise yaml.constructor.ConstructorError(
                    None, None, f'key {key!r} given twice (first on line {first})', key_node.start_mark
                )
            if isinstance(key, Hashable):
                seen[key] = key_node
        return super().construct_mapping(node, deep=deep)


_ParameterLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$'),
    list('-+0123456789'),
)


@dataclass(frozen=True)
class Param:
    """One parameter of a node: its key, kind, default and allowed values.

    Parameters
    ----------
    key : str
        Dotted name, e.g. ``'plant.numerator'``.
    kind : str
        One of :data:`KINDS`.
    default : object
        The value used when no file sets the key.
    description : str
        What the value means, with its unit.
    low, high : float, optional
        Inclusive range for ``double``/``integer`` (each element of a
        ``double_array``).
    choices : tuple of str, optional
        Allowed values of a ``string`` parameter, or of each element of a ``string_array``.
    min_length : int
        Fewest elements of an array.
    read_only : bool
        The value cannot change once the node runs (the default for loop tuning).
    shared : bool
        The key belongs to the whole run (``sample_rate``): only the ``/**`` section may set it,
        so that the nodes of a run cannot disagree on it.
    """

    key: str
    kind: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    min_length: int = 0
    read_only: bool = True
    shared: bool = False

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f'parameter {self.key}: kind {self.kind!r} is not one of {KINDS}')

    def expected(self) -> str:
        """Say in words what this parameter accepts."""
        text = {
            'double': 'a number',
            'integer': 'a whole number',
            'bool': 'true or false',
            'string': 'a string',
            'double_array': 'a list of numbers',
            'string_array': 'a list of strings',
        }[self.kind]
        if self.min_length:
            text += f' with at least {self.min_length} element(s)'
        if self.low is not None and self.high is not None:
            text += f' in [{self.low:g}, {self.high:g}]'
        elif self.low is not None:
            text += f' >= {self.low:g}'
        elif self.high is not None:
            text += f' <= {self.high:g}'
        if self.choices:
            text += (', each one of ' if self.kind == 'string_array' else ', one of ') + ', '.join(self.choices)
        return text

    def coerce(self, value: Any, *, node: str, source: str) -> Any:
        """Return ``value`` converted to this parameter's kind, or raise.

        An integer written where a double is expected is accepted (YAML ``1024``
        for ``1024.0``); a bool is never taken for a number.

        Raises
        ------
        ParameterError
            Naming the source, node, key, value and what was expected.
        """

        def fail(reason: str = '') -> ParameterError:
            return ParameterError(source, node, self.key, value, self.expected(), reason)

        if self.kind == 'double':
            return self._number(value, float, fail)
        if self.kind == 'integer':
            if isinstance(value, bool) or not isinstance(value, int):
                raise fail()
            return self._number(value, int, fail)
        if self.kind == 'bool':
            if not isinstance(value, bool):
                raise fail()
            return value
        if self.kind == 'string':
            if not isinstance(value, str):
                raise fail()
            if self.choices and value not in self.choices:
                raise fail()
            return value
        if not isinstance(value, (list, tuple)):
            raise fail()
        if len(value) < self.min_length:
            raise fail('too few elements' if value else 'the list is empty')
        if self.kind == 'string_array':
            if not all(isinstance(v, str) for v in value):
                raise fail()
            unknown = [v for v in value if self.choices and v not in self.choices]
            if unknown:
                raise fail(f'not one of them: {", ".join(unknown)}')
            return tuple(value)
        return tuple(self._number(v, float, fail) for v in value)

    def _number(self, value: Any, cast: type, fail: Any) -> Any:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise fail()
        number = cast(value)
        if not math.isfinite(number):
            raise fail('not finite')
        if cast is int and not INT64_MIN <= number <= INT64_MAX:
            raise fail('past the 64-bit range of a ROS 2 integer parameter')
        if self.low is not None and number < self.low:
            raise fail()
        if self.high is not None and number > self.high:
            raise fail()
        return number


@dataclass(frozen=True)
class Schema:
    """The parameters of one node, by key."""

    node: str
    params: tuple[Param, ...]
    _by_key: dict[str, Param] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        by_key = {p.key: p for p in self.params}
        if len(by_key) != len(self.params):
            raise ValueError(f'schema {self.node}: duplicate keys')
        object.__setattr__(self, '_by_key', by_key)

    def __getitem__(self, key: str) -> Param:
        return self._by_key[key]

    def __contains__(self, key: object) -> bool:
        return key in self._by_key

    def defaults(self) -> dict[str, Any]:
        """All keys with their default values."""
        return {p.key: p.coerce(p.default, node=self.node, source=DEFAULT_SOURCE) for p in self.params}

    def validate(self, values: Mapping[str, Sourced]) -> dict[str, Any]:
        """Check every given value, fill in defaults, refuse unknown keys.

        Parameters
        ----------
        values : mapping of str to Sourced
            Key -> (value, file it came from), as :func:`load_parameter_files` gives.

        Returns
        -------
        dict
            Every key of the schema with a value of its kind.

        Raises
        ------
        ParameterError
            For the first unknown key or bad value, naming the file.
        """
        out = self.defaults()
        for key, sourced in values.items():
            param = self._by_key.get(key)
            if param is None:
                close = [k for k in self._by_key if k.split('.')[-1] == key.split('.')[-1]]
                hint = f'; did you mean {close[0]}?' if close else ''
                raise ParameterError(
                    sourced.source,
                    self.node,
                    key,
                    sourced.value,
                    f'one of the known keys of node {self.node}{hint}',
                    'unknown key',
                )
            out[key] = param.coerce(sourced.value, node=self.node, source=sourced.source)
        return out


@dataclass(frozen=True)
class Sourced:
    """A parameter value and the file (or other place) it came from."""

    value: Any
    source: str


ParameterSet = dict[str, dict[str, Sourced]]
"""Node name -> dotted key -> sourced value."""


def bundled_parameter_file(name: str) -> Path:
    """Path of a parameter file shipped with riac (``'setup_a'`` or ``'setup_a.yaml'``)."""
    filename = name if name.endswith('.yaml') else f'{name}.yaml'
    path = Path(str(resources.files('riac_params') / filename))
    if not path.is_file():
        shipped = sorted(p.name for p in bundled_parameter_files())
        raise FileNotFoundError(f'{filename} is not a bundled parameter file; bundled: {", ".join(shipped)}')
    return path


def bundled_parameter_files() -> list[Path]:
    """Every parameter file shipped with riac."""
    root = Path(str(resources.files('riac_params')))
    return sorted(root.glob('*.yaml'))


def resolve_parameter_file(name: str | Path) -> Path:
    """A path as given if it exists, else a bundled file of that name."""
    path = Path(name)
    if path.is_file():
        return path
    if path.parent == Path('.'):
        return bundled_parameter_file(str(name))
    raise FileNotFoundError(f'{path}: no such parameter file')


def parse_value(text: str) -> Any:
    """The value of a command-line rule ``key:=text``, read as YAML as rcl reads it (``5.0``, ``true``, ``[a, b]``)."""
    try:
        return yaml.load(text, Loader=_ParameterLoader)
    except yaml.YAMLError:
        return text


def load_parameter_files(
    files: Iterable[str | Path], *, sections: Collection[str] | None = PARAMETER_SECTIONS
) -> ParameterSet:
    """Read ROS 2 parameter YAML files; later files override earlier ones.

    Each file is read within limits (:data:`MAX_FILE_BYTES`, :data:`MAX_EXPANDED_NODES` once its
    aliases are expanded, :data:`MAX_DEPTH`), as UTF-8.

    Parameters
    ----------
    files : iterable of str or Path
        Paths, or names of bundled files (:func:`resolve_parameter_file`).
    sections : collection of str, optional
        The node names a section may have (default: riac's nodes and studies); a namespaced name
        (``/rig1/actuator``) is checked by its last part, and rcl's wildcards (``/**``, ``/rig1/*``)
        are always accepted. ``None`` accepts any section.

    Raises
    ------
    ParameterError
        When a file is too large, not UTF-8, not YAML within the limits, not of the
        ``node: ros__parameters: {...}`` form, or has a section of an unknown node.
    """
    merged: ParameterSet = {}
    for name in files:
        path = resolve_parameter_file(name)
        source = str(path)
        document = _read_yaml(path)
        if document is None:
            continue
        if not isinstance(document, dict):
            raise ParameterError(source, '-', '-', document, 'a mapping of node names')
        for node, section in document.items():
            node_name = str(node).lstrip('/') if node != WILDCARD else WILDCARD
            if sections is not None:
                _check_section(source, str(node), sections)
            if not isinstance(section, dict) or set(section) != {'ros__parameters'}:
                raise ParameterError(source, node_name, '-', section, 'a mapping with the one key ros__parameters')
            params = section['ros__parameters'] or {}
            if not isinstance(params, dict):
                raise ParameterError(source, node_name, 'ros__parameters', params, 'a mapping of parameters')
            target = merged.setdefault(node_name, {})
            for key, value in _flatten(params):
                target[key] = Sourced(value, source)
    return merged


def _read_yaml(path: Path) -> Any:
    """The YAML document of ``path``, read within the limits; raise a :class:`ParameterFileError`.

    A file read before and unchanged since (same size, modification time and inode) is not parsed
    again: a copy of its document is returned.
    """
    stat = path.stat()
    key = (str(path.resolve()), stat.st_size, stat.st_mtime_ns, stat.st_ino)
    if key not in _DOCUMENTS:
        document = _parse_yaml(path, stat.st_size)
        if len(_DOCUMENTS) >= _DOCUMENTS_KEPT:
            del _DOCUMENTS[next(iter(_DOCUMENTS))]
        _DOCUMENTS[key] = document
    return copy.deepcopy(_DOCUMENTS[key])


def _parse_yaml(path: Path, size: int) -> Any:
    """The YAML document of ``path`` (of ``size`` bytes), parsed within the limits."""
    source = str(path)
    if size > MAX_FILE_BYTES:
        raise ParameterFileError(
            source, 'the file', f'{size} bytes', f'a parameter file of at most {MAX_FILE_BYTES} bytes'
        )
    data = path.read_bytes()
    try:
        text = data.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise ParameterFileError(
            source, f'byte {exc.start}', f'0x{data[exc.start]:02x}', 'UTF-8 text', 'not UTF-8; save the file as UTF-8'
        ) from None
    loader = _ParameterLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_expansion(node, source)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        where, problem = yaml_error_parts(exc)
        raise ParameterFileError(source, where, '-', 'valid YAML', problem) from None
    except RecursionError:
        raise ParameterFileError(source, 'the document', '-', f'at most {MAX_DEPTH} levels of nesting') from None
    finally:
        loader.dispose()


def _check_expansion(root: yaml.Node, source: str) -> None:
    """Refuse a document nested deeper than :data:`MAX_DEPTH` or larger than :data:`MAX_EXPANDED_NODES` expanded.

    An alias is a reference to an earlier node, so a few lines can stand for billions of nodes
    (an "alias bomb"): the expanded size is counted over the node graph without expanding it.
    """
    sizes: dict[int, int] = {}

    def expanded(node: yaml.Node, depth: int) -> int:
        known = sizes.get(id(node))
        if known is not None:
            if known < 0:
                raise ParameterFileError(source, f'line {node.start_mark.line + 1}', '-', 'no recursive alias')
            return known
        if depth > MAX_DEPTH:
            raise ParameterFileError(
                source, f'line {node.start_mark.line + 1}', '-', f'at most {MAX_DEPTH} levels of nesting'
            )
        sizes[id(node)] = -1
        total = 1
        if isinstance(node, yaml.SequenceNode):
            total += sum(expanded(item, depth + 1) for item in node.value)
        elif isinstance(node, yaml.MappingNode):
            total += sum(expanded(key, depth + 1) + expanded(value, depth + 1) for key, value in node.value)
        if total > MAX_EXPANDED_NODES:
            raise ParameterFileError(
                source,
                f'line {node.start_mark.line + 1}',
                f'{total}+ nodes once its aliases are expanded',
                f'a document of at most {MAX_EXPANDED_NODES} nodes (an alias bomb?)',
            )
        sizes[id(node)] = total
        return total

    expanded(root, 0)


def _check_section(source: str, node: str, sections: Collection[str]) -> None:
    """Refuse a section whose node name (its last part, for a namespaced name) is not one of ``sections``."""
    last = node.rstrip('/').rpartition('/')[2] if node.strip('/') else node
    if node == WILDCARD or set(last) <= {'*'} or last in sections:
        return
    known = sorted(sections)
    close = difflib.get_close_matches(last, known, n=1)
    hint = f'; did you mean {close[0]}?' if close else ''
    raise ParameterFileError(
        source,
        f'section {node}',
        '-',
        f'{WILDCARD} or a node name: {", ".join(known)}{hint}',
        'unknown node name: its parameters would apply to no node',
    )


def check_root_namespace(parameter_set: ParameterSet, sections: Collection[str] = PARAMETER_SECTIONS) -> None:
    """Refuse a section that addresses no node of the root namespace, where ``riac run`` starts every node.

    A section such as ``rig1/actuator`` would apply to no node of such a run (rcl would only warn),
    and its values would be left out silently.

    Raises
    ------
    ParameterFileError
        Naming the section's file and the section.
    """
    for section, values in parameter_set.items():
        if values and not any(section_matches(section, node_fqn(name)) for name in sections):
            source = next(iter(values.values())).source
            last = section.rpartition('/')[2]
            raise ParameterFileError(
                source,
                f'section {section}',
                '-',
                f'a section of a node in the root namespace, where riac run starts its nodes: {last} or /**/{last}',
                'addresses no node of this run',
            )


#: What a namespace wildcard of a section name stands for (rcl's).
_NAME_PATTERNS = {'**': '(?:/[^/]+)*', '*': '/[^/]+'}


def node_fqn(node: str, namespace: str = '/') -> str:
    """The fully qualified name of node ``node`` in ``namespace`` (``/rig1/recorder``)."""
    return namespace.rstrip('/') + '/' + node


def section_matches(section: str, fqn: str) -> bool:
    """Does the parameter-file section ``section`` address the node ``fqn``, as rcl matches it?

    A section is a node name as the file spells it, without its leading ``/``: ``recorder`` is the
    node ``/recorder`` only (the root namespace), ``rig1/recorder`` the one in ``/rig1``; ``/*``
    stands for one namespace level and ``/**`` for any number of them, so ``/**/recorder``
    addresses a node named ``recorder`` in any namespace and ``/**`` every node.
    """
    if section == WILDCARD:
        return True
    pattern = ''.join(_NAME_PATTERNS.get(part, '/' + re.escape(part)) for part in section.split('/'))
    return re.fullmatch(pattern, fqn) is not None


def node_values(parameter_set: ParameterSet, node: str, namespace: str = '/') -> dict[str, Sourced]:
    """The values for ``node`` in ``namespace``: every section that addresses it (:func:`section_matches`).

    Sections apply in the order the files first name them, a later one overriding an earlier one
    key by key, as rcl resolves them (a node's own section after ``/**`` wins over it).
    """
    fqn = node_fqn(node, namespace)
    values: dict[str, Sourced] = {}
    for section, section_values in parameter_set.items():
        if section_matches(section, fqn):
            values.update(section_values)
    return values


def validated(
    parameter_set: ParameterSet, schema: Schema, *, strict_wildcard: bool = False, fqn: str | None = None
) -> dict[str, Any]:
    """Validate the values of the node ``fqn`` (default: ``schema.node`` in the root namespace).

    The values are those of every section that addresses the node (:func:`node_values`).

    Keys of the wildcard section that this node does not know are ignored
    (they belong to other nodes) unless ``strict_wildcard``.

    Raises
    ------
    ParameterError
        For an unknown key or a bad value; or a shared key (``sample_rate``) set in a node section
        rather than in ``/**``.
    """
    fqn = fqn if fqn is not None else node_fqn(schema.node)
    values: dict[str, Sourced] = {}
    for section, section_values in parameter_set.items():
        if not section_matches(section, fqn):
            continue
        wildcard = section == WILDCARD
        for key, sourced in section_values.items():
            known = key in schema
            if not wildcard and known and schema[key].shared:
                raise ParameterError(
                    sourced.source,
                    schema.node,
                    key,
                    sourced.value,
                    'no value in a node section: every node of a run shares it; set it once, in the /** section',
                    'shared key',
                )
            if wildcard and not (strict_wildcard or known):
                continue
            values[key] = sourced
    return schema.validate(values)


def _flatten(mapping: Mapping[str, Any], prefix: str = '') -> Iterable[tuple[str, Any]]:
    for key, value in mapping.items():
        dotted = f'{prefix}{key}'
        if isinstance(value, dict):
            yield from _flatten(value, dotted + '.')
        else:
            yield dotted, value


def format_yaml_section(node: str, values: Mapping[str, Any], keys: Sequence[str] | None = None) -> str:
    """Render values as a ``node: ros__parameters:`` YAML snippet (doubles keep a '.')."""
    tree: dict[str, Any] = {}
    for key in keys if keys is not None else sorted(values):
        parts = key.split('.')
        level = tree
        for part in parts[:-1]:
            level = level.setdefault(part, {})
        level[parts[-1]] = _yaml_value(values[key])
    return yaml.safe_dump({node: {'ros__parameters': tree}}, sort_keys=False, default_flow_style=None)


def _yaml_value(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_yaml_value(v) for v in value]
    if isinstance(value, float):
        return float(value)
    return value


def any_namespace(node: str) -> str:
    """The section that addresses node ``node`` in any namespace (``**/recorder``, ``/**/recorder`` in a file)."""
    node = str(node)
    return node if node == WILDCARD or node.startswith('**/') else '**/' + node.lstrip('/')


def overlay(parameter_set: ParameterSet, node: str, values: Mapping[str, Any], source: str) -> ParameterSet:
    """A copy of ``parameter_set`` in which ``values`` win for ``node`` in any namespace (or every node).

    What a caller lays over the files (a command-line option, a run's bag path) must win over every
    section of them that addresses the node, whatever its namespace. A node's values go into its
    ``**/<node>`` section, which is moved last (later sections win, as rcl applies them); the
    wildcard's are set in ``/**`` and taken out of every other section, which would otherwise win.
    """
    out = {name: dict(section) for name, section in parameter_set.items()}
    name = any_namespace(node)
    if name == WILDCARD:
        for section in out.values():
            for key in values:
                section.pop(key, None)
        section = out.setdefault(WILDCARD, {})
    else:
        section = out.pop(name, {})
        out[name] = section
    for key, value in values.items():
        section[key] = Sourced(value, source)
    return out


def dump_parameter_set(parameter_set: ParameterSet) -> str:
    """The whole merged set as one ROS 2 parameter file, its sections in their order (later ones win in rcl)."""
    return ''.join(
        format_yaml_section(_section_key(name), {k: v.value for k, v in section.items()})
        for name, section in parameter_set.items()
    )


def _section_key(section: str) -> str:
    """A section name as a file spells it: ``/**`` as is, a node with its leading ``/`` (``/**/recorder``)."""
    return section if section == WILDCARD else '/' + section
