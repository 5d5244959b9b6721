"""The compiled kernels the package ships: numba's cache files of every kernel, for one numba, Python and machine.

The kernels compile for numba's ``generic`` CPU (portable x86-64 code; the golden motion is the same bits as the
host's own code), so numba's cache files of one machine load on any other x86-64 with the same numba and Python.
``compiled.zip`` holds them with a manifest of what they were compiled for (:func:`target`); ``python -m
fightdemo.warmup --ship`` writes it (a test checks it against the kernels' source). :func:`seed` copies them into
numba's cache folder before the stage modules are imported (the guvectorized ones compile at import), once per
target; where they do not fit (another numba or Python, changed kernels, a user's own NUMBA_CPU_NAME) nothing is
copied and the kernels compile as before (:mod:`fightdemo.warmup`). Nothing here imports a stage module.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from fightdemo.warmup import SIGNATURES

HERE = Path(__file__).parent
ARCHIVE = HERE / "compiled.zip"
MANIFEST = "manifest.json"  # in ARCHIVE: what the files were compiled for
STAGES = ("rotation", "series", "root_space", "locomotion", "layering", "character", "contacts")


@functools.cache
def sources_key() -> str:
    """A hash of what the compiled kernels depend on in this package: the stage modules' source and the recorded
    argument types (read once per process: the seeding and the precompile's marker both need it)."""
    key = hashlib.blake2b(SIGNATURES.read_bytes(), digest_size=8)
    for m in STAGES:
        key.update((HERE / f"{m}.py").read_bytes())
    return key.hexdigest()


def _platform() -> dict:
    return {
        "platform": sys.platform,
        "machine": platform.machine(),
        "python": f"{sys.version_info[0]}.{sys.version_info[1]}{getattr(sys, 'abiflags', '')}",
    }


def fits_platform() -> bool:
    """Whether the shipped archive was compiled on this OS, machine and Python (read before numba is imported)."""
    made = manifest()
    return made is not None and all(made.get(k) == v for k, v in _platform().items())


def target() -> dict:
    """What numba's cache files of this process are compiled for: OS, machine, Python, numba, LLVM's target triple,
    numba's CPU name and features, the optimisation level and the kernels' source."""
    import llvmlite.binding as llvm
    import numba

    return {
        **_platform(),
        "numba": numba.__version__,
        "triple": llvm.get_process_triple(),
        "cpu": numba.config.CPU_NAME,
        "features": numba.config.CPU_FEATURES,
        "opt": int(numba.config.OPT),
        "sources": sources_key(),
    }


def cache_folder() -> Path | None:
    """numba's cache folder of the stage modules, found by numba's own locators (NUMBA_CACHE_DIR, else
    ``__pycache__`` beside them when writable, else the user's cache); None where none is usable."""
    from numba import config
    from numba.core import caching

    if getattr(config, "CACHE_LOCATOR_CLASSES", None):  # the user's own locators: their folder is theirs to find
        return None
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # the public name since numba 0.62 or so
    source = str(HERE / "rotation.py")
    for cls in impl._locator_classes:
        locator = cls.from_function(cache_folder, source)
        if locator is not None:
            return Path(locator.get_cache_path())
    return None


def manifest() -> dict | None:
    """The shipped archive's manifest (None: no readable archive)."""
    try:
        with zipfile.ZipFile(ARCHIVE) as z:
            return json.loads(z.read(MANIFEST))
    except Exception:  # missing, damaged (zlib.error, ...) or not JSON
        return None


def _marker(folder: Path, want: dict) -> Path:
    """The file that says ``folder`` holds the shipped files of ``want``."""
    key = hashlib.blake2b(json.dumps(want, sort_keys=True).encode(), digest_size=8)
    return folder / f"fightdemo-shipped-{key.hexdigest()}"


def seed() -> bool:
    """Copy the shipped cache files into numba's cache folder, once per :func:`target`, where they were compiled for
    it; whether the shipped files are there for this process. Each file is written under a name of its own beside its
    place and renamed into it, so a reader (another process starting too) never sees half of one. Any failure
    copies nothing more and answers False: the kernels then compile as without the archive."""
    try:
        want, folder = target(), cache_folder()
        if folder is None or manifest() != want:
            return False
        marker = _marker(folder, want)
        if marker.exists():
            return True
        with zipfile.ZipFile(ARCHIVE) as z:
            for name in z.namelist():
                if name != MANIFEST:
                    data = z.read(name)
                    fd, part = tempfile.mkstemp(prefix=f".{name}.", dir=folder)
                    with os.fdopen(fd, "wb") as f:
                        f.write(data)
                    os.replace(part, folder / name)
        marker.write_text("seeded from the shipped compiled.zip\n")
        return True
    except Exception:  # a damaged archive (zlib.error, ...), an unwritable folder, numba's internals moved
        return False


def ship(out: Path = ARCHIVE) -> dict:
    """Compile every kernel in an empty cache (a fresh process) and write its cache files with their manifest to
    ``out``; returns the manifest."""
    with tempfile.TemporaryDirectory(prefix="fightdemo-ship-") as tmp:
        env = {**os.environ, "NUMBA_CACHE_DIR": tmp, "FIGHTDEMO_NO_SHIPPED_KERNELS": "1", "NUMBA_CPU_NAME": "generic"}
        code = (
            "import json; from fightdemo import warmup; from fightdemo.kernels import shipped; "
            "warmup.compile_share(0, 1); print(json.dumps(shipped.target()))"
        )
        run = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True)
        made = json.loads(run.stdout.strip().splitlines()[-1])
        files = sorted(f for f in Path(tmp).rglob("*") if f.suffix in (".nbi", ".nbc"))
        if not files:
            raise RuntimeError(f"{tmp}: numba wrote no cache files")
        part = out.with_suffix(".part")
        with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as z:
            info = zipfile.ZipInfo(MANIFEST, (1980, 1, 1, 0, 0, 0))
            z.writestr(info, json.dumps(made, indent=1, sort_keys=True) + "\n", zipfile.ZIP_DEFLATED, 9)
            for f in files:  # fixed dates: the same files make the same archive
                z.writestr(zipfile.ZipInfo(f.name, (1980, 1, 1, 0, 0, 0)), f.read_bytes(), zipfile.ZIP_DEFLATED, 9)
        shutil.move(part, out)
    return made
