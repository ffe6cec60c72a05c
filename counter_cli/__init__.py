"""counter: cooperative MAV/SUAV urban surveillance simulation and its data pipeline."""

import hashlib
import os
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

try:
    __version__ = version("counter")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

PRODUCER = f"counter {__version__}"


def _keyed_numba_cache() -> None:
    """Point numba's on-disk cache at a folder keyed by this package's source files.

    numba trusts a cached function while its own file is unchanged, so an edit to a function
    it inlines or calls from another module would leave stale machine code in use. With the
    folder keyed by every source file's name, size and modification time, any edit (or a
    checkout of another revision) starts a fresh cache instead: one recompilation, never
    stale code. ``NUMBA_CACHE_DIR`` set by the user wins.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    root = Path(__file__).resolve().parent
    h = hashlib.sha256(str(root).encode())
    for p in sorted(root.rglob("*.py")):
        st = p.stat()
        h.update(f"{p.relative_to(root)}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    cache_dir = str(base / "counter" / "numba" / h.hexdigest()[:16])
    os.environ["NUMBA_CACHE_DIR"] = cache_dir
    if "numba" in sys.modules:  # imported before us: its config has already been read
        sys.modules["numba"].config.CACHE_DIR = cache_dir


_keyed_numba_cache()
