"""JAX's persistent compilation cache, for attjax's programs: ``enable_compile_cache``.

Nearly all of a first call's time is tracing and compiling (a tensor fit of one body: 3.1 of
its 3.35 s), and a compiled program does not outlive its process unless JAX keeps it on disk.
attjax never turns that on by itself (it never changes JAX's configuration); the ``attjax``
command does, and a notebook or script makes one call.
"""

import os
import pathlib

from . import _program_store

CACHE_ENV = "JAX_COMPILATION_CACHE_DIR"
# JAX caches only programs that took at least a second to compile by default; most of attjax's
# take less (a tensor fit compiles 23, most in 0.01-0.7 s), and loading one is faster than
# compiling it, so every program is kept.
MIN_COMPILE_SECONDS = 0.0
PROGRAMS = "programs"  # the program store's subfolder: traced programs (see ``_program_store``)


def default_cache_dir():
    """The folder that ``enable_compile_cache`` uses unless told otherwise.

    Returns:
        ``$JAX_COMPILATION_CACHE_DIR`` if set, else ``jax-cache`` in the user's cache folder
        (``platformdirs.user_cache_dir("attjax")``: ``~/.cache/attjax/jax-cache`` on Linux,
        ``~/Library/Caches/attjax/jax-cache`` on macOS), a ``pathlib.Path``.

    >>> default_cache_dir().name == "jax-cache" or "JAX_COMPILATION_CACHE_DIR" in os.environ
    True
    """
    if os.environ.get(CACHE_ENV):
        return pathlib.Path(os.environ[CACHE_ENV]).expanduser()
    import platformdirs

    return pathlib.Path(platformdirs.user_cache_dir("attjax")) / "jax-cache"


def enable_compile_cache(path=None, *, programs=True):
    """Keep every compiled program on disk, so that a later process loads it instead of compiling it.

    Turns on JAX's persistent compilation cache (process-wide: it changes JAX's configuration,
    which attjax itself never does unasked) in ``path``, and lowers its thresholds so that
    attjax's programs, most of which compile in under a second, are kept too. It also keeps
    attjax's traced programs in ``path/programs`` (``jax.export``), so that a later process
    neither traces nor lowers them again, only loads them. Call it once, before the first
    computation (a later call still works: the cache is started again). The cache is an
    ordinary folder: delete it to clear it; its size grows with each new program (tens of kB
    each) and is not capped.

    Arguments:
        path: the cache's folder (created if missing); ``None`` for ``default_cache_dir()``.
        programs: also keep the traced programs (``path/programs``); ``False`` keeps only the
            compiled ones, so that every program is traced again (as when debugging a trace).

    Returns:
        The folder, a ``pathlib.Path``.

    >>> import jax, tempfile
    >>> before = jax.config.jax_compilation_cache_dir
    >>> enable_compile_cache(tempfile.mkdtemp()).is_dir()
    True
    >>> _ = enable_compile_cache(before, programs=False)  # back to the folder in use before
    """
    import jax
    from jax.experimental.compilation_cache import compilation_cache

    folder = pathlib.Path(path).expanduser() if path is not None else default_cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    compilation_cache.reset_cache()  # a cache checked (and found off) by an earlier compilation
    _program_store.use_folder(folder / PROGRAMS if programs else None)
    return folder
