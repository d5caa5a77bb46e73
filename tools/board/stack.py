"""Worst-case stack of a call tree from GCC's ``-fstack-usage`` and ``-fcallgraph-info=su`` files.

``-fstack-usage`` writes ``file:line:col:function<TAB>bytes<TAB>qualifier`` per function (``.su``);
the qualifier must be ``static`` (a ``dynamic`` frame, from a VLA or ``alloca``, has no bound).
``-fcallgraph-info=su`` writes the call graph of each translation unit as VCG text (``.ci``):
``node: { title: "f" label: "f\\nfile:line:col\\nN bytes (static)" }`` for a function defined there,
``node: { title: "g" ... }`` without a size for a callee defined elsewhere, and
``edge: { sourcename: "f" targetname: "g" }``.  An indirect call is an edge to ``__indirect_call``.

The worst stack of an entry function is the largest sum of frames along any call chain from it.  The
graph must be a tree we can bound: no recursion (a cycle), no indirect call, no callee whose frame is
unknown (a library function compiled without ``-fstack-usage``).  Each of those raises
:class:`StackError` with the chain that shows it.

Library code in the image (libgcc's run-time helpers: ``__aeabi_ldivmod`` for an ``int64_t`` division;
newlib's ``memcpy`` for a large struct copy) has no ``.su`` record; :func:`helper_frame` bounds it from its
disassembly in the linked image instead: every instruction that lowers SP (``push``, ``stmdb sp!``,
``vpush``, a pre-indexed store to ``[sp, #-N]!``, ``sub sp``) is summed, whatever the path (an upper
bound), and its ``bl`` / tail-branch targets are its callees.  An instruction that writes SP any other way
raises :class:`StackError`.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

INDIRECT = "__indirect_call"
_SU_LINE = re.compile(r"^(?P<loc>.*):(?P<func>[^:\t]+)\t(?P<bytes>\d+)\t(?P<qual>[\w,]+)$")
_NODE = re.compile(r'node:\s*\{\s*title:\s*"(?P<title>[^"]+)"\s*label:\s*"(?P<label>[^"]*)"')
_EDGE = re.compile(r'edge:\s*\{\s*sourcename:\s*"(?P<src>[^"]+)"\s*targetname:\s*"(?P<dst>[^"]+)"')
_LABEL_STACK = re.compile(r"(\d+) bytes \((\w+)")


class StackError(ValueError):
    """The call graph cannot be bounded (recursion, indirect call, unknown or dynamic frame)."""


_INSN = re.compile(r"^\s*[0-9a-f]+:\s+(?P<op>[a-z][\w.]*)\s*(?P<args>.*?)\s*(@.*)?$")
_TARGET = re.compile(r"<(?P<name>[^>+]+)(\+0x[0-9a-f]+)?>")
_REG_LIST = re.compile(r"\{(?P<regs>[^}]*)\}")
_PRE_INDEXED = re.compile(r"\[sp,\s*#-(?P<n>\d+)\]!$")
_SUB_SP = re.compile(r"^sp,\s*(sp,\s*)?#(?P<n>\d+)$")


def _list_bytes(regs: str) -> int:
    """Bytes a register list takes: r/s registers 4 each, d registers 8 (ranges ``r4-r7``, ``d8-d9``)."""
    total = 0
    for part in (p.strip() for p in regs.split(",") if p.strip()):
        lo, _, hi = part.partition("-")
        size = 8 if lo.startswith("d") else 4
        if hi:
            total += size * (int(hi.lstrip("rsd")) - int(lo.lstrip("rsd")) + 1)
        else:
            total += size
    return total


def helper_frame(name: str, disassembly: str) -> tuple[int, set[str]]:
    """(stack bytes, callees) of function ``name`` from its ``objdump -d --no-show-raw-insn`` text."""
    frame = 0
    callees: set[str] = set()
    for line in disassembly.splitlines():
        m = _INSN.match(line)
        if m is None:
            continue
        op, args = m["op"], m["args"]
        base = op.split(".")[0]
        if base in ("push", "vpush") or (base.startswith("stmdb") and args.startswith("sp!")):
            frame += _list_bytes(_REG_LIST.search(args)["regs"])  # type: ignore[index]
        elif base.startswith("str") and _PRE_INDEXED.search(args):
            frame += int(_PRE_INDEXED.search(args)["n"])  # type: ignore[index]
        elif base == "sub" and _SUB_SP.match(args):
            frame += int(_SUB_SP.match(args)["n"])  # type: ignore[index]
        elif re.match(r"^sp\b", args) and base not in ("add", "ldr", "cmp", "ldmia", "pop", "vpop"):
            raise StackError(f"{name}: SP written by '{op} {args}', no bound from the disassembly")
        if base in ("bl", "blx", "b") or (base.startswith("b") and len(base) == 3):  # b, bl, b<cond>
            t = _TARGET.search(args)
            if t is not None and t["name"] != name:
                callees.add(t["name"])
            elif base == "blx" and t is None:
                callees.add(INDIRECT)
    return frame, callees


@dataclass(slots=True)
class CallGraph:
    """Frame size per function (bytes) and its callees, merged over all translation units."""

    frame_bytes: dict[str, int] = field(default_factory=dict)
    qualifier: dict[str, str] = field(default_factory=dict)
    location: dict[str, str] = field(default_factory=dict)
    callees: dict[str, set[str]] = field(default_factory=dict)

    def add_helper(self, name: str, frame: int, callees: set[str], where: str) -> None:
        """A function without a ``.su`` record, bounded another way (:func:`helper_frame`)."""
        self.frame_bytes[name] = frame
        self.qualifier[name] = "static"
        self.location[name] = where
        self.callees[name] = set(callees)

    @classmethod
    def from_files(cls, su_files: Iterable[Path], ci_files: Iterable[Path]) -> CallGraph:
        g = cls()
        for su in su_files:
            for line in su.read_text().splitlines():
                m = _SU_LINE.match(line.strip())
                if m is None:
                    continue
                func = m["func"]
                g.frame_bytes[func] = int(m["bytes"])
                g.qualifier[func] = m["qual"]
                g.location[func] = m["loc"]
        for ci in ci_files:
            text = ci.read_text()
            for m in _NODE.finditer(text):
                title = m["title"]
                g.callees.setdefault(title, set())
                s = _LABEL_STACK.search(m["label"])
                if s is not None and title not in g.frame_bytes:
                    g.frame_bytes[title] = int(s.group(1))
                    g.qualifier[title] = s.group(2)
            for m in _EDGE.finditer(text):
                g.callees.setdefault(m["src"], set()).add(m["dst"])
        return g

    def worst(self, entry: str) -> tuple[int, tuple[str, ...]]:
        """(bytes, call chain) of the deepest stack from ``entry``; raises :class:`StackError`."""
        if entry not in self.frame_bytes:
            raise StackError(f"{entry}: no stack-usage record (was it compiled with -fstack-usage?)")
        memo: dict[str, tuple[int, tuple[str, ...]]] = {}

        def visit(func: str, chain: tuple[str, ...]) -> tuple[int, tuple[str, ...]]:
            if func in chain:
                raise StackError("recursion: " + " -> ".join((*chain, func)))
            if func == INDIRECT:
                raise StackError("indirect call (function pointer): " + " -> ".join(chain))
            if func in memo:
                return memo[func]
            if func not in self.frame_bytes:
                raise StackError(
                    f"{func}: frame unknown (defined outside the measured sources): " + " -> ".join(chain)
                )
            qual = self.qualifier.get(func, "static")
            if qual != "static":
                raise StackError(f"{func}: {qual} stack frame has no compile-time bound")
            best = (0, ())
            for callee in sorted(self.callees.get(func, ())):
                sub = visit(callee, (*chain, func))
                if sub[0] > best[0] or not best[1]:
                    best = sub
            res = (self.frame_bytes[func] + best[0], (func, *best[1]))
            memo[func] = res
            return res

        return visit(entry, ())
