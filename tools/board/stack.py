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


@dataclass(slots=True)
class CallGraph:
    """Frame size per function (bytes) and its callees, merged over all translation units."""

    frame_bytes: dict[str, int] = field(default_factory=dict)
    qualifier: dict[str, str] = field(default_factory=dict)
    location: dict[str, str] = field(default_factory=dict)
    callees: dict[str, set[str]] = field(default_factory=dict)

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
