"""Install the Debian packages, fetch the stock kernel and build/cache the guest initramfs.

Everything here runs on the host. Nothing is installed into ``/boot``: the kernel package is fetched with
``apt-get download`` and unpacked with ``dpkg-deb -x`` into a scratch directory, from which only
``vmlinuz`` and the few modules the guest needs are kept in the cache::

    $XDG_CACHE_HOME/piezo-abs/vcan-guest/<kernel-version>/   (default ~/.cache/...)
        linux-image-<kver>.deb      the downloaded package (kept, so a module-list change only re-unpacks)
        vmlinuz                     the kernel (bzImage)
        vmlinux                     the same, uncompressed, booted via its PVH entry (faster under TCG)
        modules/<name>.ko           needed modules, decompressed (busybox insmod loads plain ELF only)
        modules.json                the requested list and the resolved load order
        initrd-<key>.cpio.gz        busybox-static + modules + the init scripts; <key> hashes all inputs
"""

from __future__ import annotations

import contextlib
import fcntl
import gzip
import hashlib
import io
import json
import logging
import lzma
import os
import re
import shutil
import stat
import subprocess
import tempfile
import time
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from tools.vcan_guest.scripts import STAGE1_INIT, STAGE2_INIT

log = logging.getLogger("vcan-guest")

#: Bump when the initramfs layout changes in a way the hashed inputs do not capture.
FORMAT_VERSION = 1

#: Modules loaded in the guest, in this order (measured in shared/reference/vcan-vm.md, plus
#: virtio_console for the virtio-serial ports that carry the command's stdout/stderr).
#: Dependencies found in modules.dep are inserted before the module that needs them;
#: modules built into the kernel are skipped.
GUEST_MODULES: tuple[str, ...] = (
    "virtio_ring",
    "virtio",
    "virtio_pci_modern_dev",
    "virtio_pci_legacy_dev",
    "virtio_pci",
    "netfs",
    "fscache",
    "9pnet",
    "9pnet_virtio",
    "9p",
    "virtio_console",
    "overlay",
    "can-dev",
    "can",
    "can-raw",
    "vcan",
)

#: Host binaries the VM path needs, and the Debian package that provides each.
VM_PACKAGES: dict[str, str] = {
    "qemu-system-x86_64": "qemu-system-x86",
    "busybox": "busybox-static",
    "candump": "can-utils",
}
KERNEL_META_PACKAGE = "linux-image-amd64"
#: Wait for a dpkg lock held by another apt run instead of failing at once.
APT_LOCK_WAIT = "DPkg::Lock::Timeout=300"
BUSYBOX_STATIC = Path("/bin/busybox")
_MOD_SUFFIXES = (".ko.xz", ".ko.zst", ".ko.gz", ".ko")


class GuestUnavailableError(RuntimeError):
    """The QEMU guest cannot be provided on this host (the message is one line, for the user)."""


@dataclass(frozen=True)
class GuestImage:
    """A ready-to-boot kernel + initramfs pair from the cache."""

    kernel_version: str
    vmlinuz: Path
    initrd: Path


def cache_root() -> Path:
    """``$XDG_CACHE_HOME/piezo-abs/vcan-guest`` (default ``~/.cache/piezo-abs/vcan-guest``)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "piezo-abs" / "vcan-guest"


def is_root() -> bool:
    """True when running as uid 0 (needed for apt-get install)."""
    return os.geteuid() == 0


def _run(
    argv: Sequence[str], *, cwd: Path | None = None, quiet: bool = True
) -> subprocess.CompletedProcess[str]:
    """Run a host tool with an explicit argument list; capture its output."""
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive", LC_ALL="C")
    return subprocess.run(
        list(argv), cwd=cwd, env=env, text=True, capture_output=quiet, check=False, stdin=subprocess.DEVNULL
    )


@contextlib.contextmanager
def _timed(what: str) -> Iterator[None]:
    """Log ``what`` on stderr, then how long it took."""
    log.info("%s ...", what)
    t0 = time.monotonic()
    yield
    log.info("%s: done in %.1f s", what, time.monotonic() - t0)


@contextlib.contextmanager
def _cache_lock(root: Path) -> Iterator[None]:
    """Serialize cache builds between concurrent harness processes."""
    root.mkdir(parents=True, exist_ok=True)
    with (root / ".lock").open("w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


# --------------------------------------------------------------------------------------------- apt
_apt_updated = False


def _apt_update() -> None:
    global _apt_updated
    if _apt_updated:
        return
    with _timed("apt-get update"):
        _run(["apt-get", "-o", APT_LOCK_WAIT, "update"])
    _apt_updated = True


def can_install() -> bool:
    """True when missing Debian packages could be installed here (root and apt-get present)."""
    return is_root() and shutil.which("apt-get") is not None


def missing_packages() -> list[str]:
    """Debian packages whose binaries are not on PATH (busybox must be the static one)."""
    missing = []
    for binary, package in VM_PACKAGES.items():
        if binary == "busybox":
            if not BUSYBOX_STATIC.is_file():
                missing.append(package)
        elif shutil.which(binary) is None:
            missing.append(package)
    return missing


def ensure_packages(*, install: bool = True) -> None:
    """Install qemu-system-x86, busybox-static and can-utils when missing.

    Raises:
        GuestUnavailableError: a package is missing and cannot be installed.
    """
    missing = missing_packages()
    if not missing:
        return
    if not install:
        raise GuestUnavailableError(f"missing Debian packages {' '.join(missing)} and --no-install was given")
    if not can_install():
        raise GuestUnavailableError(
            f"missing Debian packages {' '.join(missing)}; run as root on Debian "
            f"(apt-get install {' '.join(missing)})"
        )
    argv = ["apt-get", "-o", APT_LOCK_WAIT, "install", "-y", "-q", "--no-install-recommends", *missing]
    with _timed(f"apt-get install {' '.join(missing)}"):
        res = _run(argv)
        if res.returncode != 0:
            _apt_update()
            res = _run(argv)
    if res.returncode != 0 or missing_packages():
        tail = (res.stderr or res.stdout or "").strip().splitlines()[-1:] or ["?"]
        raise GuestUnavailableError(f"apt-get install {' '.join(missing)} failed: {tail[0]}")


# ------------------------------------------------------------------------------------------ kernel
def _newest_cached_kernel() -> str | None:
    root = cache_root()
    if not root.is_dir():
        return None
    found = sorted(p.parent.name for p in root.glob("*/vmlinuz"))
    return found[-1] if found else None


def kernel_version(*, install: bool = True) -> str:
    """The kernel version of Debian's current ``linux-image-amd64`` (e.g. ``6.1.0-58-amd64``).

    Looked up with ``apt-cache depends linux-image-amd64``; falls back to the newest cached kernel
    when apt knows nothing (non-Debian host, no package lists).
    """
    pat = re.compile(r"Depends:\s+linux-image-(\d\S*)")
    if shutil.which("apt-cache"):
        for attempt in range(2):
            res = _run(["apt-cache", "depends", KERNEL_META_PACKAGE])
            m = pat.search(res.stdout or "")
            if m:
                return m.group(1)
            if attempt == 0 and install and can_install():
                _apt_update()
            else:
                break
    cached = _newest_cached_kernel()
    if cached:
        log.info("apt knows no %s; using the cached kernel %s", KERNEL_META_PACKAGE, cached)
        return cached
    raise GuestUnavailableError(
        f"cannot find the kernel package: `apt-cache depends {KERNEL_META_PACKAGE}` gave nothing"
    )


def _norm(name: str) -> str:
    return name.replace("-", "_")


def _strip_mod_suffix(path: str) -> str:
    base = path.rsplit("/", 1)[-1]
    for suf in _MOD_SUFFIXES:
        if base.endswith(suf):
            return base[: -len(suf)]
    return base


def resolve_modules(moddir: Path, wanted: Sequence[str]) -> list[tuple[str, str]]:
    """Resolve ``wanted`` module names to a load order using ``modules.dep``.

    Returns:
        ``(name, relative path)`` pairs in load order, dependencies first, builtins dropped.

    Raises:
        GuestUnavailableError: a module is neither a loadable module nor built in.
    """
    deps: dict[str, list[str]] = {}
    paths: dict[str, str] = {}
    depfile = moddir / "modules.dep"
    if depfile.exists():
        for line in depfile.read_text().splitlines():
            if ":" not in line:
                continue
            head, _, tail = line.partition(":")
            name = _norm(_strip_mod_suffix(head))
            paths[name] = head.strip()
            deps[name] = [_norm(_strip_mod_suffix(d)) for d in tail.split()]
    else:
        # a package unpacked with dpkg-deb has no modules.dep (depmod runs at install time): index the
        # files by name and read each needed module's own ``depends=`` from its .modinfo section
        for f in moddir.rglob("*.ko*"):
            if f.name.endswith(_MOD_SUFFIXES):
                paths.setdefault(_norm(_strip_mod_suffix(f.name)), str(f.relative_to(moddir)))

    def deps_of(name: str) -> list[str]:
        if name not in deps:
            deps[name] = _modinfo_depends(_decompress_module(moddir / paths[name]))
        return deps[name]

    builtin: set[str] = set()
    builtin_file = moddir / "modules.builtin"
    if builtin_file.exists():
        builtin = {_norm(_strip_mod_suffix(x)) for x in builtin_file.read_text().split()}

    order: list[tuple[str, str]] = []
    seen: set[str] = set()

    def visit(name: str, chain: tuple[str, ...]) -> None:
        if name in seen:
            return
        if name not in paths:
            if name in builtin:
                log.debug("module %s is built into the kernel", name)
                seen.add(name)
                return
            raise GuestUnavailableError(
                f"kernel module {name} not found in {moddir} (needed by {' > '.join(chain)})"
            )
        seen.add(name)
        for dep in deps_of(name):
            visit(dep, (*chain, name))
        order.append((name, paths[name]))

    for want in wanted:
        visit(_norm(want), ())
    return order


def _decompress_module(src: Path) -> bytes:
    """Return the plain ELF of a ``.ko``, ``.ko.xz``, ``.ko.gz`` or ``.ko.zst`` module."""
    data = src.read_bytes()
    name = src.name
    if name.endswith(".ko.xz"):
        return lzma.decompress(data)
    if name.endswith(".ko.gz"):
        return gzip.decompress(data)
    if name.endswith(".ko.zst"):
        zstd = shutil.which("zstd") or shutil.which("unzstd")
        if zstd is None:
            raise GuestUnavailableError(f"{name} is zstd-compressed; install the Debian package zstd")
        res = subprocess.run([zstd, "-d", "-c", str(src)], capture_output=True, check=False)
        if res.returncode != 0:
            raise GuestUnavailableError(f"zstd cannot decompress {src}")
        return res.stdout
    return data


def _modinfo_depends(elf: bytes) -> list[str]:
    """The ``depends=`` list of a module's .modinfo section (NUL-separated ``key=value`` strings)."""
    i = elf.find(b"\0depends=")
    if i < 0:
        return []
    value = elf[i + len(b"\0depends=") : elf.index(b"\0", i + 1)].decode()
    return [_norm(d) for d in value.split(",") if d]


def _kernel_ready(kdir: Path, wanted: Sequence[str]) -> bool:
    meta = kdir / "modules.json"
    if not (kdir / "vmlinuz").is_file() or not meta.is_file():
        return False
    try:
        info = json.loads(meta.read_text())
    except ValueError:
        return False
    return info.get("wanted") == list(wanted) and all(
        (kdir / "modules" / f"{n}.ko").is_file() for n in info.get("order", [])
    )


def fetch_kernel(kver: str, wanted: Sequence[str] = GUEST_MODULES) -> Path:
    """Make sure ``<cache>/<kver>/`` holds vmlinuz and the decompressed modules; return that dir."""
    kdir = cache_root() / kver
    if _kernel_ready(kdir, wanted):
        return kdir
    for tool in ("apt-get", "dpkg-deb"):
        if shutil.which(tool) is None:
            raise GuestUnavailableError(f"no cached guest kernel and no {tool} to fetch linux-image-{kver}")
    kdir.mkdir(parents=True, exist_ok=True)
    pkg = f"linux-image-{kver}"
    debs = sorted(kdir.glob(f"{pkg}_*.deb"))
    if not debs:
        with _timed(f"apt-get download {pkg}"):
            res = _run(["apt-get", "download", "-q", pkg], cwd=kdir)
            if res.returncode != 0 and can_install():
                _apt_update()
                res = _run(["apt-get", "download", "-q", pkg], cwd=kdir)
        debs = sorted(kdir.glob(f"{pkg}_*.deb"))
        if res.returncode != 0 or not debs:
            tail = (res.stderr or "").strip().splitlines()[-1:] or ["?"]
            raise GuestUnavailableError(f"apt-get download {pkg} failed: {tail[0]}")
    with (
        tempfile.TemporaryDirectory(prefix="unpack-", dir=kdir) as tmp,
        _timed(f"dpkg-deb -x {debs[-1].name}"),
    ):
        res = _run(["dpkg-deb", "-x", str(debs[-1]), tmp])
        if res.returncode != 0:
            raise GuestUnavailableError(f"dpkg-deb -x {debs[-1]} failed: {res.stderr.strip()}")
        root = Path(tmp)
        vmlinuz = root / "boot" / f"vmlinuz-{kver}"
        moddir = root / "lib" / "modules" / kver
        if not vmlinuz.is_file() or not moddir.is_dir():
            raise GuestUnavailableError(f"{debs[-1].name} has no boot/vmlinuz-{kver} or lib/modules/{kver}")
        order = resolve_modules(moddir, wanted)
        mdir = kdir / "modules"
        shutil.rmtree(mdir, ignore_errors=True)
        mdir.mkdir()
        for name, rel in order:
            (mdir / f"{name}.ko").write_bytes(_decompress_module(moddir / rel))
        shutil.copyfile(vmlinuz, kdir / "vmlinuz")
        for stale in (kdir / "vmlinux", kdir / "vmlinux.none"):
            stale.unlink(missing_ok=True)
        (kdir / "modules.json").write_text(
            json.dumps({"wanted": list(wanted), "order": [n for n, _ in order]}, indent=1) + "\n"
        )
    log.info("guest kernel %s: modules %s", kver, " ".join(n for n, _ in order))
    for other in cache_root().iterdir():  # drop kernels of older Debian point releases
        if other != kdir and (other / "modules.json").is_file():
            log.info("removing the cached kernel %s", other.name)
            shutil.rmtree(other, ignore_errors=True)
    return kdir


# ------------------------------------------------------------------------------- PVH vmlinux boot
def _has_pvh_note(elf: bytes) -> bool:
    """True when an ELF64 kernel carries the Xen PVH entry note (XEN_ELFNOTE_PHYS32_ENTRY = 18).

    QEMU boots such an uncompressed ``vmlinux`` directly, which skips the in-guest decompression of
    the bzImage (about 2 s under TCG).
    """
    if elf[:5] != b"\x7fELF\x02":
        return False
    phoff = int.from_bytes(elf[0x20:0x28], "little")
    phentsize = int.from_bytes(elf[0x36:0x38], "little")
    phnum = int.from_bytes(elf[0x38:0x3A], "little")
    for i in range(phnum):
        ph = elf[phoff + i * phentsize : phoff + (i + 1) * phentsize]
        if int.from_bytes(ph[0:4], "little") != 4:  # PT_NOTE
            continue
        off, size = int.from_bytes(ph[8:16], "little"), int.from_bytes(ph[32:40], "little")
        pos, end = off, off + size
        while pos + 12 <= end:
            namesz, descsz, ntype = (int.from_bytes(elf[pos + k : pos + k + 4], "little") for k in (0, 4, 8))
            name = elf[pos + 12 : pos + 12 + namesz].rstrip(b"\0")
            if name == b"Xen" and ntype == 18:
                return True
            pos += 12 + (namesz + 3) // 4 * 4 + (descsz + 3) // 4 * 4
    return False


def _extract_vmlinux(bzimage: bytes) -> bytes | None:
    """The uncompressed ELF inside a bzImage (xz or gzip payload), or None."""
    for magic, decomp in ((b"\xfd7zXZ\x00", lzma.LZMADecompressor), (b"\x1f\x8b\x08", None)):
        i = bzimage.find(magic)
        if i < 0:
            continue
        try:
            if decomp is None:
                out = zlib.decompressobj(16 + zlib.MAX_WBITS).decompress(bzimage[i:])
            else:
                out = decomp().decompress(bzimage[i:])
        except (lzma.LZMAError, zlib.error):
            continue
        if out[:4] == b"\x7fELF":
            return out
    return None


def boot_kernel(kdir: Path) -> Path:
    """``vmlinux`` (uncompressed, PVH entry) when it can be made from ``vmlinuz``, else ``vmlinuz``."""
    vmlinux, none_marker = kdir / "vmlinux", kdir / "vmlinux.none"
    if vmlinux.is_file():
        return vmlinux
    if not none_marker.exists():
        with _timed("extracting vmlinux for PVH boot"):
            elf = _extract_vmlinux((kdir / "vmlinuz").read_bytes())
            if elf is not None and _has_pvh_note(elf):
                tmp = vmlinux.with_suffix(".tmp")
                tmp.write_bytes(elf)
                tmp.replace(vmlinux)
                return vmlinux
            none_marker.write_text("no PVH-bootable vmlinux in this bzImage\n")
    return kdir / "vmlinuz"


# --------------------------------------------------------------------------------------- initramfs
class _Cpio:
    """Minimal writer for the ``newc`` cpio format the kernel unpacks as an initramfs."""

    def __init__(self) -> None:
        self.buf = io.BytesIO()
        self.ino = 1

    def _entry(self, name: str, mode: int, data: bytes = b"", rdev: tuple[int, int] = (0, 0)) -> None:
        nm = name.encode() + b"\0"
        fields = (self.ino, mode, 0, 0, 1, 0, len(data), 0, 0, rdev[0], rdev[1], len(nm), 0)
        self.ino += 1
        self.buf.write(b"070701" + b"".join(b"%08X" % f for f in fields) + nm)
        self.buf.write(b"\0" * (-(110 + len(nm)) % 4))
        self.buf.write(data)
        self.buf.write(b"\0" * (-len(data) % 4))

    def dir(self, name: str) -> None:
        self._entry(name, stat.S_IFDIR | 0o755)

    def file(self, name: str, data: bytes, perm: int = 0o644) -> None:
        self._entry(name, stat.S_IFREG | perm, data)

    def chardev(self, name: str, major: int, minor: int) -> None:
        self._entry(name, stat.S_IFCHR | 0o600, rdev=(major, minor))

    def finish(self) -> bytes:
        self._entry("TRAILER!!!", 0)
        return self.buf.getvalue()


def build_initramfs(kdir: Path, *, force: bool = False) -> Path:
    """Build (or reuse) ``initrd-<key>.cpio.gz`` in ``kdir``; the key hashes every input."""
    order = json.loads((kdir / "modules.json").read_text())["order"]
    busybox = BUSYBOX_STATIC.read_bytes()
    h = hashlib.sha256(f"format={FORMAT_VERSION}\n".encode())
    for part in (STAGE1_INIT.encode(), STAGE2_INIT.encode(), busybox, "\n".join(order).encode()):
        h.update(hashlib.sha256(part).digest())
    mods = {n: (kdir / "modules" / f"{n}.ko").read_bytes() for n in order}
    for n in order:
        h.update(hashlib.sha256(mods[n]).digest())
    target = kdir / f"initrd-{h.hexdigest()[:16]}.cpio.gz"
    if target.is_file() and not force:
        return target
    with _timed("building the guest initramfs"):
        cp = _Cpio()
        for d in ("bin", "dev", "proc", "sys", "newroot", "job", "lib", "lib/modules"):
            cp.dir(d)
        cp.chardev("dev/console", 5, 1)
        cp.file("bin/busybox", busybox, 0o755)
        cp.file("init", STAGE1_INIT.encode(), 0o755)
        cp.file("stage2", STAGE2_INIT.encode(), 0o755)
        cp.file("modules.order", ("\n".join(order) + "\n").encode())
        for n in order:
            cp.file(f"lib/modules/{n}.ko", mods[n])
        tmp = target.with_suffix(".tmp")
        tmp.write_bytes(gzip.compress(cp.finish(), compresslevel=6))
        tmp.replace(target)
    for old in kdir.glob("initrd-*.cpio.gz"):
        if old != target:
            old.unlink(missing_ok=True)
    return target


def prepare(*, install: bool = True, rebuild: bool = False) -> GuestImage:
    """Install what is missing, fetch the kernel and build the initramfs; return the cached image.

    Raises:
        GuestUnavailableError: something cannot be provided (the message says what).
    """
    ensure_packages(install=install)
    kver = kernel_version(install=install)
    with _cache_lock(cache_root()):
        kdir = fetch_kernel(kver)
        initrd = build_initramfs(kdir, force=rebuild)
        kernel = boot_kernel(kdir)
    return GuestImage(kernel_version=kver, vmlinuz=kernel, initrd=initrd)
