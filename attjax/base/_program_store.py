"""Traced programs kept on disk, so that a later process neither traces nor lowers them again.

JAX's persistent cache keeps compiled programs, but a new process still traces each function
to a jaxpr and lowers it to StableHLO before it can look the program up. For a first tensor fit
of one body, with every program in that cache, that is 1.7 of its 2.3 s. ``enable_compile_cache``
therefore also turns on this store (in ``programs/`` inside the cache's folder): the first call
of an attjax program at some shapes exports it (``jax.export``) and writes it there; a later
process deserializes it and only looks up its compiled form.

A program is kept only where its key says everything that decides what it computes:

- attjax's own source (a hash of every module), jax's and jaxlib's versions, the backend and
  its device, and the configuration that changes what a trace produces (``TRACE_FLAGS``);
- the program (module and name; only module-level functions of attjax, never a closure);
- its static arguments and the structure of its array arguments, written out in full
  (``stable_text``): numbers, strings, tuples, numpy arrays, and attjax's own dataclasses,
  enums and functions. Anything else, such as a user's function, makes the call unstorable,
  and it is traced as usual;
- each array argument's shape, dtype and weak type.

A program that cannot be exported (a host callback, an effect) is marked as such on disk and
traced as usual; so is every call under a debugging flag (``BYPASS_FLAGS``). A record that cannot
be read is replaced. Records are written atomically: a file in the folder is whole or absent.
"""

import collections
import dataclasses
import enum
import functools
import hashlib
import inspect
import pathlib
import pickle
import sys

import jax
import numpy as np

from ._checkpoint import atomic_write

FORMAT = 1  # the records' layout; a new layout gets a new number, so old records are not read
SUFFIX = ".jaxprogram"
# configuration that changes what tracing a function produces
TRACE_FLAGS = ("jax_enable_x64", "jax_numpy_dtype_promotion", "jax_numpy_rank_promotion",
               "jax_default_matmul_precision", "jax_default_prng_impl", "jax_threefry_partitionable",
               "jax_softmax_custom_jvp", "jax_use_direct_linearize",
               "jax_export_calling_convention_version")  # fmt: skip
# debugging modes, which need a real trace every time
BYPASS_FLAGS = ("jax_disable_jit", "jax_debug_nans", "jax_debug_infs", "jax_enable_checks")
_PLAIN = (type(None), bool, int, float, complex, str, bytes)
_typeof = getattr(jax, "typeof", None) or jax.core.get_aval

_folder = None
_memory = {}  # key -> (call, out_tree), or None for an unstorable call
_static_texts = {}  # (program, static values) -> their stable text
_tree_texts = {}  # treedef -> its stable text
# this process's records: "exported" (and written), "loaded" (read back), "unstorable" (traced)
counts = collections.Counter()


class Unstorable(Exception):
    """A value whose text would not say everything about it (a user's function, an object)."""


def use_folder(folder):
    """Keep programs in ``folder`` (``None``: keep none, trace every program as usual)."""
    global _folder
    _folder = None if folder is None else pathlib.Path(folder)
    if _folder is not None:
        _folder.mkdir(parents=True, exist_ok=True)
    _memory.clear()


def folder():
    """The folder programs are kept in, or ``None`` when the store is off."""
    return _folder


def _ours(obj):
    """Whether ``obj`` (a class or function) is attjax's own, so that the source hash covers it."""
    module = getattr(obj, "__module__", None) or ""
    return (module == "attjax" or module.startswith("attjax.")) and "<locals>" not in obj.__qualname__


def stable_text(value):
    """A text that says everything about ``value`` and is the same in every process, or
    ``Unstorable``.

    >>> stable_text((1, 2.5, "rk4", None))
    "(1, 2.5, 'rk4', None)"
    """
    if isinstance(value, _PLAIN):
        return repr(value)
    if isinstance(value, tuple | list):
        inner = ", ".join(stable_text(x) for x in value)
        return f"{type(value).__name__}({inner})" if type(value) not in (tuple, list) else f"({inner})"
    if isinstance(value, dict):
        items = sorted((stable_text(k), stable_text(v)) for k, v in value.items())
        return "{" + ", ".join(f"{k}: {v}" for k, v in items) + "}"
    if isinstance(value, np.ndarray | np.generic):
        array = np.ascontiguousarray(value)
        return f"array({array.dtype.str}, {array.shape}, {hashlib.sha256(array.tobytes()).hexdigest()})"
    if isinstance(value, np.dtype):
        return f"dtype({value.str})"
    if isinstance(value, type) and (_ours(value) or value.__module__ == "builtins"):
        return f"class {value.__module__}.{value.__qualname__}"
    kind = type(value)
    if _ours(kind) and isinstance(value, enum.Enum):
        return f"{kind.__module__}.{kind.__qualname__}.{value.name}"
    if _ours(kind) and dataclasses.is_dataclass(value):
        names = [field.name for field in dataclasses.fields(value)]
        fields = ", ".join(f"{name}={stable_text(getattr(value, name))}" for name in names)
        return f"{kind.__module__}.{kind.__qualname__}({fields})"
    function = inspect.unwrap(value) if inspect.isfunction(value) else None  # under a decorator too
    if function is not None and _ours(function) and not function.__code__.co_freevars:
        # the line tells apart two lambdas of one module (the source's hash covers the rest)
        return f"function {function.__module__}.{function.__qualname__}:{function.__code__.co_firstlineno}"
    raise Unstorable(f"{kind.__qualname__} has no stable text")


def _tree_text(treedef):
    """``stable_text`` of a pytree's structure (its node types and their static data)."""
    text = _tree_texts.get(treedef)
    if text is None:
        if treedef.num_nodes == 1 and treedef.num_leaves == 1:
            text = "*"
        else:
            kind, data = treedef.node_data()
            if not (_ours(kind) or kind.__module__ == "builtins"):
                raise Unstorable(f"a pytree node {kind.__qualname__}")
            children = ", ".join(_tree_text(child) for child in treedef.children())
            text = f"{kind.__module__}.{kind.__qualname__}[{stable_text(data)}]({children})"
        _tree_texts[treedef] = text
    return text


@functools.cache
def _process_text():
    """What every key of this process shares: attjax's source, jax's versions, the device."""
    source = hashlib.sha256()
    package = pathlib.Path(__file__).resolve().parents[1]
    for path in sorted(package.rglob("*.py")):
        source.update(str(path.relative_to(package)).encode() + b"\0" + path.read_bytes())
    import jaxlib

    device = jax.devices()[0]
    versions = f"jax {jax.__version__}; jaxlib {jaxlib.__version__}; python {sys.version_info[:2]}"
    return f"format {FORMAT}; attjax {source.hexdigest()}; {versions}; {device.platform} {device.device_kind}"


def _function(program):
    """The program's function itself, under any decorator (a type checker's)."""
    return inspect.unwrap(program._fn)


@functools.cache
def _signature(program):
    """``(signature, static parameter names)`` of a program, or ``None`` if calls cannot be keyed
    (``*args``, positional-only parameters, a closure or a function not attjax's)."""
    fn = _function(program)
    if not (inspect.isfunction(fn) and _ours(fn)) or fn.__code__.co_freevars:
        return None
    signature = inspect.signature(fn)
    parameters = list(signature.parameters.values())
    if any(p.kind not in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) for p in parameters):
        return None
    options = program._jit_options
    numbers = options.get("static_argnums", ())
    numbers = {numbers} if isinstance(numbers, int) else set(numbers)
    names = options.get("static_argnames", ())
    names = {names} if isinstance(names, str) else set(names)
    static = frozenset(p.name for i, p in enumerate(parameters) if i in numbers or p.name in names)
    return signature, static


def _leaf_text(x):
    if isinstance(x, jax.Array) and x.committed and x.sharding != _default_sharding():
        raise Unstorable("an array on another device")
    aval = _typeof(x)
    return f"{aval.dtype.str}{list(aval.shape)}{'w' if aval.weak_type else ''}"


def call(program, args, kwargs, compiler_options):
    """``program(*args, **kwargs)`` through the store, or ``NotImplemented`` where the call is
    not kept (then the caller traces it as usual). ``program`` is a ``_compile.Program`` or
    ``LoopCompiler``: its function ``_fn``, compiled with ``jax.jit(_fn, **_jit_options)``."""
    if _folder is None or any(getattr(jax.config, flag) for flag in BYPASS_FLAGS):
        return NotImplemented
    keyed = _signature(program)
    if keyed is None:
        return NotImplemented
    signature, static_names = keyed
    bound = signature.bind(*args, **kwargs)
    bound.apply_defaults()
    arguments = bound.arguments
    static = tuple((name, arguments[name]) for name in arguments if name in static_names)
    dynamic = {name: value for name, value in arguments.items() if name not in static_names}
    leaves, treedef = jax.tree_util.tree_flatten(dynamic)
    try:
        static_text = _static_texts.get((program, static))
        if static_text is None:
            static_text = _static_texts[(program, static)] = stable_text(dict(static))
        key = (program, static_text, _tree_text(treedef), tuple(_leaf_text(x) for x in leaves),
               tuple(getattr(jax.config, flag) for flag in TRACE_FLAGS))  # fmt: skip
    except (Unstorable, TypeError):
        return NotImplemented
    entry = _memory.get(key, False)
    if entry is False:
        entry = _memory[key] = _load_or_export(program, key, dict(static), treedef, leaves, compiler_options)
    if entry is None:
        return NotImplemented
    run, out_tree = entry
    return jax.tree_util.tree_unflatten(out_tree, run(*leaves))


def _key_text(program, key):
    fn = _function(program)
    return f"{_process_text()}; {fn.__module__}.{fn.__qualname__}; {key[1:]}"


def _load_or_export(program, key, static, treedef, leaves, compiler_options):
    """The call's ``(run, out_tree)`` from its record, exported and written first if it has
    none; ``None`` if it cannot be kept."""
    text = _key_text(program, key)
    name = f"{_function(program).__qualname__}-{hashlib.sha256(text.encode()).hexdigest()[:32]}{SUFFIX}"
    path = _folder / name
    record, exported = _read(path, text), None
    fresh = record is None
    if fresh:
        record, exported = _export(program, text, static, treedef, leaves)
        _write(path, record)
    if record.get("unstorable"):
        counts["unstorable"] += 1
        return None
    counts["exported" if fresh else "loaded"] += 1
    if exported is None:  # read back: deserialized (a fresh export is used as it is)
        from jax import export

        exported = export.deserialize(bytearray(record["exported"]))
    # every argument placed on the default device, committed or not: one compiled program
    run = jax.jit(exported.call, in_shardings=_default_sharding(), compiler_options=compiler_options)
    return run, record["out_tree"]


@functools.cache
def _default_sharding():
    return jax.sharding.SingleDeviceSharding(jax.devices()[0])


def _export(program, text, static, treedef, leaves):
    """``(record, exported)``: the program exported at these arguments and its new record, or
    ``None`` and a record that marks it unstorable."""
    from jax import export

    out = {}

    def flat(*leaves):
        result = program._fn(**static, **jax.tree_util.tree_unflatten(treedef, leaves))
        flat_result, out["tree"] = jax.tree_util.tree_flatten(result)
        return flat_result

    try:
        exported = export.export(jax.jit(flat))(*leaves)
        _tree_text(out["tree"])  # the outputs' classes must be attjax's own too
        return {"key": text, "exported": bytes(exported.serialize()), "out_tree": out["tree"]}, exported
    except Exception as error:  # noqa: BLE001 - any failure to export means: trace it as usual
        # (an error in the call itself is raised again by the usual trace, which the caller runs)
        return {"key": text, "unstorable": f"{type(error).__name__}: {error}"[:500]}, None


def _read(path, text):
    """The record at ``path`` if it is whole and is for ``text``, else ``None``."""
    try:
        with open(path, "rb") as file:
            record = pickle.load(file)
        return record if record.get("key") == text else None
    except Exception:  # noqa: BLE001 - missing, partial or from another layout: export anew
        return None


def _write(path, record):
    """Write ``record`` atomically (a temporary file renamed over ``path``)."""
    try:
        atomic_write(path, lambda file: pickle.dump(record, file))
    except OSError:  # a read-only or full folder: the program still runs, it is only not kept
        pass
