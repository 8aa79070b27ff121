"""Keep numba's disk cache of the package's kernels in step with their sources
(docs/method.md §12, "Cold start and the cache").

numba keys a cached kernel on the source file that defines it, and nothing else: a
kernel that calls (and inlines) a kernel of another module keeps its old machine code
when only that other module changed. :func:`refresh` runs at the import of every kernel
module, before numba loads or compiles anything there: for each directory where numba
caches the package's kernels, it compares a hash of all the kernel modules' sources
with the stamp stored there, and when they differ it removes the cached kernels
(``*.nbi``, ``*.nbc``) of those modules, which are then compiled again (about 50 s).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["KERNEL_MODULES", "STAMP", "kernel_sources_digest", "refresh", "refresh_directory"]

PACKAGE = Path(__file__).resolve().parents[1]
#: every module of the package that defines numba kernels (a test checks the list)
KERNEL_MODULES = ("certify/compiled_cable.py", "certify/compiled_enclosure.py",
                  "certify/compiled_hessian.py", "certify/compiled_residual.py",
                  "certify/interval/kernels.py", "certify/interval/linalg.py",
                  "certify/interval/pairs.py", "certify/interval/scalar.py",
                  "kinematics/compiled.py")
#: the stamp file, in each cache directory
STAMP = "cdpr_accuracy_kernels.sha256"

_done = False


def kernel_sources_digest() -> str:
    """SHA-256 of the kernel modules' sources, in :data:`KERNEL_MODULES` order."""
    h = hashlib.sha256()
    for rel in KERNEL_MODULES:
        h.update(rel.encode())
        h.update((PACKAGE / rel).read_bytes())
    return h.hexdigest()


def refresh_directory(directory: Path, digest: str, modules: tuple[str, ...]) -> bool:
    """In ``directory``: when its stamp is not ``digest``, remove the cached kernels of
    ``modules`` (module base names, e.g. ``"pairs"``) and write the stamp. Returns
    True when something was stale. A directory that cannot be written is left alone
    (numba then compiles without caching there).
    """
    stamp = directory / STAMP
    try:
        if stamp.read_text().strip() == digest:
            return False
    except OSError:
        pass
    try:
        directory.mkdir(parents=True, exist_ok=True)
        for f in directory.iterdir():
            if f.suffix in (".nbi", ".nbc") and f.name.split(".", 1)[0] in modules:
                f.unlink(missing_ok=True)
        tmp = directory / f"{STAMP}.{os.getpid()}"
        tmp.write_text(digest + "\n")
        tmp.replace(stamp)
    except OSError:
        return False
    return True


def _cache_directory(py_file: Path) -> Path | None:
    """The directory where numba caches the kernels of ``py_file`` (its own choice of
    locator: next to the source when writable, else the user cache directory).
    """
    try:
        from numba.core.caching import CacheImpl
    except ImportError:                      # another numba layout: nothing to refresh
        return None
    for cls in CacheImpl._locator_classes:
        try:
            loc = cls.from_function(refresh, str(py_file))  # type: ignore[attr-defined]
        except Exception:                    # noqa: BLE001 (a locator that does not apply)
            loc = None
        if loc is not None:
            return Path(loc.get_cache_path())
    return None


def refresh() -> None:
    """Remove stale cached kernels of the package (once per process; module doc)."""
    global _done
    if _done:
        return
    _done = True
    digest = kernel_sources_digest()
    by_dir: dict[Path, list[str]] = {}
    for rel in KERNEL_MODULES:
        py_file = PACKAGE / rel
        directory = _cache_directory(py_file)
        if directory is not None:
            by_dir.setdefault(directory, []).append(py_file.stem)
    for directory, modules in by_dir.items():
        refresh_directory(directory, digest, tuple(modules))
