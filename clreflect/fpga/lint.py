"""kernel_lint: the rules of the FPGA-portable OpenCL C subset (docs/design.md) that clang does not check.

Pure Python and textual (no pyopencl, no compiler): comments and string contents are
blanked first, keeping every line number, then each rule scans the code. The strict
compile in tests/fpga/test_portability.py checks the rest (syntax, types, `double`
with fp64 disabled). Rules:

  image-type      image / sampler types and image builtins (buffers only)
  double          the `double` type, the cl_khr_fp64 pragma
  double-literal  a floating literal without an `f` suffix (a double constant)
  vec3            3-element vector types (float3, int3, ...) and vload3/vstore3
  fma             the fma()/mad() builtins (software-emulated, ~10x slower, on PoCL 3.0)
  restrict        a `__global` pointer parameter without `restrict`
  const-input     a `__global` pointer parameter the function never writes, without `const`
  recursion       a function that calls itself, directly or through other functions here
  function-pointer, goto
  printf          printf outside an `#ifdef CLR_DEBUG` block
  work-group-size a `__kernel` without `reqd_work_group_size`
  unbounded-loop  `while` / `do` loops, and `for` loops with no bound in their condition
  size_t-arg      size_t / ptrdiff_t / intptr_t kernel arguments
  struct-arg      struct, union or other non-builtin types passed to a kernel by value
  builtin         a compiler builtin (`__builtin_*`) outside kernels/common/target.h, the one
                  header of target-only instructions behind host-set macros

CLI: `python -m clreflect.fpga.lint [FILES...]` (default: every kernel file); prints
`file:line: rule: message` per finding and exits 1 if there is any.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Finding", "lint_source", "lint_file", "kernel_files", "strip_comments", "main"]


@dataclass(frozen=True)
class Finding:
    """One rule violation at `file:line`."""

    file: str
    line: int
    rule: str
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.rule}: {self.message}"


# --------------------------------------------------------------------------- text


def strip_comments(text: str, blank_strings: bool = True) -> str:
    """`text` with comments (and, by default, string/char literal contents) replaced by
    spaces; newlines and therefore line numbers and offsets are kept."""
    out = list(text)
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        nxt = text[i + 1] if i + 1 < n else ""
        if c == "/" and nxt == "/":
            j = i
            while j < n and text[j] != "\n":
                # a backslash-newline continues a // comment onto the next line
                if text[j] == "\\" and j + 1 < n and text[j + 1] == "\n":
                    out[j] = " "
                    j += 2
                    continue
                out[j] = " "
                j += 1
            i = j
        elif c == "/" and nxt == "*":
            end = text.find("*/", i + 2)
            end = n if end < 0 else end + 2
            for j in range(i, end):
                if text[j] != "\n":
                    out[j] = " "
            i = end
        elif c in "\"'":
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                if text[j] == "\\" and j + 1 < n:
                    if blank_strings and text[j + 1] != "\n":
                        out[j] = out[j + 1] = " "
                    j += 2
                    continue
                if blank_strings:
                    out[j] = " "
                j += 1
            i = j + 1
        else:
            i += 1
    return "".join(out)


_DIRECTIVE = re.compile(r"^[ \t]*#[ \t]*(\w+)?(.*)$")


def _directive_lines(code: str) -> list:
    """Per line (0-based): the directive's name ('define', 'if', ...; '' for a bare '#')
    where the line belongs to a preprocessor directive, including backslash
    continuations; None elsewhere."""
    lines = code.split("\n")
    flags = [None] * len(lines)
    cont = None
    for k, line in enumerate(lines):
        m = _DIRECTIVE.match(line)
        if cont is not None or m:
            flags[k] = cont if cont is not None else (m.group(1) or "")
            cont = flags[k] if line.rstrip().endswith("\\") else None
    return flags


def _blank_directives(code: str) -> str:
    """`code` with preprocessor directive lines blanked (for structural parsing)."""
    lines = code.split("\n")
    for k, kind in enumerate(_directive_lines(code)):
        if kind is not None:
            lines[k] = " " * len(lines[k])
    return "\n".join(lines)


_DEBUG_MACRO = "CLR_DEBUG"


def _debug_lines(code: str) -> list:
    """Per line (0-based): True inside a branch that is compiled only when CLR_DEBUG is defined."""
    lines = code.split("\n")
    stack = []  # per open conditional: "debug", "nodebug" or "other"
    pos = re.compile(rf"^(?:defined\s*\(?\s*{_DEBUG_MACRO}\s*\)?|{_DEBUG_MACRO})$")
    neg = re.compile(rf"^!\s*(?:defined\s*\(?\s*{_DEBUG_MACRO}\s*\)?|{_DEBUG_MACRO})$")
    result = []
    for line in lines:
        m = _DIRECTIVE.match(line)
        if m and m.group(1):
            word, rest = m.group(1), m.group(2).strip()
            if word == "ifdef":
                stack.append("debug" if rest == _DEBUG_MACRO else "other")
            elif word == "ifndef":
                stack.append("nodebug" if rest == _DEBUG_MACRO else "other")
            elif word == "if":
                stack.append("debug" if pos.match(rest) else "nodebug" if neg.match(rest) else "other")
            elif word == "elif" and stack:
                stack[-1] = "other"
            elif word == "else" and stack:
                stack[-1] = {"debug": "nodebug", "nodebug": "debug"}.get(stack[-1], "other")
            elif word == "endif" and stack:
                stack.pop()
        result.append("debug" in stack)
    return result


def _line_of(code: str, offset: int) -> int:
    return code.count("\n", 0, offset) + 1


def _match_close(code: str, open_at: int, opener: str, closer: str) -> int:
    """Offset of the bracket closing the one at `open_at`, or -1."""
    depth = 0
    for j in range(open_at, len(code)):
        ch = code[j]
        if ch == opener:
            depth += 1
        elif ch == closer:
            depth -= 1
            if depth == 0:
                return j
    return -1


def _match_open(code: str, close_at: int, opener: str, closer: str) -> int:
    depth = 0
    for j in range(close_at, -1, -1):
        ch = code[j]
        if ch == closer:
            depth += 1
        elif ch == opener:
            depth -= 1
            if depth == 0:
                return j
    return -1


# --------------------------------------------------------------------------- functions


@dataclass
class _Param:
    text: str
    offset: int  # of the parameter text in the code

    @property
    def name(self) -> str:
        names = re.findall(r"[A-Za-z_]\w*", re.sub(r"\[[^\]]*\]", "", self.text))
        return names[-1] if names else ""


@dataclass
class _Function:
    name: str
    name_offset: int
    header: str  # from the end of the previous top-level item to the body's `{`
    params: list
    body_start: int  # offset of `{`
    body_end: int  # offset of `}`
    is_kernel: bool


_KEYWORDS = {"if", "for", "while", "switch", "return", "sizeof", "do", "else"}


def _split_params(code: str, start: int, end: int) -> list:
    """The comma-separated items of code[start:end] (a parameter list) with their offsets."""
    params, depth, item_start = [], 0, start
    for j in range(start, end + 1):
        ch = code[j] if j < end else ","
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        elif ch == "," and depth == 0:
            raw = code[item_start:j]
            lead = len(raw) - len(raw.lstrip())
            if raw.strip() and raw.strip() != "void":
                params.append(_Param(" ".join(raw.split()), item_start + lead))
            item_start = j + 1
    return params


def _functions(code: str) -> list:
    """Function definitions at file scope, found textually (directives already blanked)."""
    funcs, item_start = [], 0
    j, n = 0, len(code)
    while j < n:
        ch = code[j]
        if ch == "{":  # at file scope: bodies are skipped whole
            close = _match_close(code, j, "{", "}")
            if close < 0:
                close = n - 1
            k = j - 1
            while k >= 0 and code[k].isspace():
                k -= 1
            if k >= 0 and code[k] == ")":
                # skip trailing attributes: `f(...) __attribute__((...)) {`
                par_close = k
                par_open = _match_open(code, par_close, "(", ")")
                m = re.search(r"([A-Za-z_]\w*)\s*$", code[item_start:par_open]) if par_open >= 0 else None
                while m and m.group(1) == "__attribute__":
                    k = item_start + m.start() - 1
                    while k >= 0 and code[k].isspace():
                        k -= 1
                    if k < 0 or code[k] != ")":
                        m = None
                        break
                    par_close = k
                    par_open = _match_open(code, par_close, "(", ")")
                    m = re.search(r"([A-Za-z_]\w*)\s*$", code[item_start:par_open]) if par_open >= 0 else None
                if m and m.group(1) not in _KEYWORDS:
                    header = code[item_start:j]
                    funcs.append(
                        _Function(
                            name=m.group(1),
                            name_offset=item_start + m.start(1),
                            header=header,
                            params=_split_params(code, par_open + 1, par_close),
                            body_start=j,
                            body_end=close,
                            is_kernel=re.search(r"\b(__kernel|kernel)\b", header) is not None,
                        )
                    )
            j = close + 1
            item_start = j
            continue
        if ch == ";":
            item_start = j + 1
        j += 1
    return funcs


# --------------------------------------------------------------------------- rules

_IMAGE = re.compile(
    r"\b(image[123]d(?:_array|_buffer)?(?:_depth|_msaa|_msaa_depth)?_t|sampler_t"
    r"|(?:read|write)_image[a-z]*|get_image_[a-z_]+|CLK_(?:NORMALIZED_COORDS|ADDRESS|FILTER)_\w+)\b"
)
_DOUBLE = re.compile(r"\b(double(?:2|3|4|8|16)?|cl_khr_fp64)\b")
_VEC3 = re.compile(
    r"\b((?:unsigned\s+)?(?:char|uchar|short|ushort|int|uint|long|ulong|float|double|half|bool)3"
    r"|vload3|vstore3|vload_half3|vstore_half3\w*|vloada_half3|vstorea_half3\w*)\b"
)
# Compiler builtins belong to one header, behind macros the host sets from the device profile.
_BUILTIN = re.compile(r"\b(__builtin_\w+)")
TARGET_HEADER = "target.h"
_FMA = re.compile(r"\b(fma|mad)\s*\(")
_GOTO = re.compile(r"\b(goto)\b")
_FUNC_PTR = re.compile(r"(\(\s*\*\s*(?:const\s+)?[A-Za-z_]\w*\s*\))\s*\(")
_PRINTF = re.compile(r"\bprintf\s*\(")
_WHILE = re.compile(r"\b(while|do)\b")
_FOR = re.compile(r"\bfor\s*\(")
_PP_NUMBER = re.compile(r"(?<![\w.])\.?\d(?:[eEpP][+-]|[\w.])*")
_SIZE_T = re.compile(r"\b(size_t|ptrdiff_t|intptr_t|uintptr_t)\b")
_GLOBAL = re.compile(r"\b(__global|global)\b")
_RESTRICT = re.compile(r"\b(restrict|__restrict)\b")
_BUILTIN_SCALARS = {
    "char",
    "uchar",
    "short",
    "ushort",
    "int",
    "uint",
    "long",
    "ulong",
    "float",
    "half",
    "bool",
    "unsigned",
    "signed",
}
_QUALIFIERS = {
    "const",
    "volatile",
    "__private",
    "private",
    "__constant",
    "constant",
    "__local",
    "local",
    "__global",
    "global",
    "restrict",
    "__restrict",
}
_BUILTIN_TYPE = re.compile(r"^(?:u?(?:char|short|int|long)|float|half)(?:2|4|8|16)?$")


def _is_float_literal(token: str) -> bool:
    low = token.lower()
    if low.startswith("0x"):
        return "p" in low
    return "." in low or "e" in low


def _literal_findings(code: str, name: str, directive: list) -> list:
    found = []
    for m in _PP_NUMBER.finditer(code):
        token = m.group(0)
        line = _line_of(code, m.start())
        # a macro body is code where it expands; other directives cannot hold floats
        if directive[line - 1] not in (None, "define") or not _is_float_literal(token):
            continue
        if not token.lower().endswith("f"):
            found.append(
                Finding(
                    name, line, "double-literal", f"floating literal '{token}' is a double constant; write '{token}f'"
                )
            )
    return found


def _param_type_words(param: _Param) -> list:
    return re.findall(r"[A-Za-z_]\w*", param.text.split("*")[0])


def _writes(body: str, pname: str) -> bool:
    """Whether `body` may write through pointer `pname`: an indexed/dereferenced
    assignment or increment, or any use of the pointer itself that is not `pname[...]`
    (passed to a function, offset, copied), except into a `const` pointer declaration."""
    word = re.compile(rf"\b{re.escape(pname)}\b")
    for m in word.finditer(body):
        after = body[m.end() :].lstrip()
        before = body[: m.start()].rstrip()
        if after.startswith("["):
            close = _match_close(body, body.index("[", m.end()), "[", "]")
            rest = body[close + 1 :].lstrip() if close >= 0 else ""
            if re.match(r"(?:\.\w+\s*)?(?:=(?!=)|[-+*/%&|^]=|<<=|>>=|\+\+|--)", rest):
                return True
            if before.endswith(("++", "--")):
                return True
            continue
        # a bare use: dereference, arithmetic, or passing it on
        stmt_start = (
            max(body.rfind(";", 0, m.start()), body.rfind("{", 0, m.start()), body.rfind("}", 0, m.start())) + 1
        )
        stmt = body[stmt_start : m.start()]
        if re.search(r"\bconst\b[^;=()]*\*[^;=()]*=[^;=()]*$", stmt):
            continue  # `__global const T *restrict q = pname + k;`
        return True
    return False


def _function_findings(code: str, name: str) -> list:
    found = []
    funcs = _functions(code)
    by_name = {f.name: f for f in funcs}
    calls = {}
    for f in funcs:
        body = code[f.body_start : f.body_end + 1]
        calls[f.name] = {g for g in by_name if re.search(rf"\b{re.escape(g)}\s*\(", body)}
        for p in f.params:
            is_pointer = "*" in p.text or "[" in p.text
            where = f"parameter '{p.name}' of {'kernel' if f.is_kernel else 'function'} {f.name}"
            if is_pointer and _GLOBAL.search(p.text):
                star_tail = p.text[p.text.index("*") :] if "*" in p.text else ""
                if not _RESTRICT.search(star_tail):
                    found.append(
                        Finding(
                            name, _line_of(code, p.offset), "restrict", f"__global pointer {where} is not 'restrict'"
                        )
                    )
                pointee = p.text.split("*")[0]
                if not re.search(r"\bconst\b", pointee) and not _writes(body, p.name):
                    found.append(
                        Finding(
                            name,
                            _line_of(code, p.offset),
                            "const-input",
                            f"{where} is never written; declare it '__global const'",
                        )
                    )
            if not f.is_kernel:
                continue
            m = _SIZE_T.search(p.text)
            if m:
                found.append(
                    Finding(
                        name,
                        _line_of(code, p.offset),
                        "size_t-arg",
                        f"{where} has type {m.group(1)} (device-dependent width); use int/uint",
                    )
                )
                continue
            if not is_pointer and not _IMAGE.search(p.text):  # images: reported as image-type
                words = [w for w in _param_type_words(p) if w not in _QUALIFIERS][:-1]  # drop the name
                if any(w in ("struct", "union") for w in words) or any(
                    w not in _BUILTIN_SCALARS and not _BUILTIN_TYPE.match(w) for w in words
                ):
                    found.append(
                        Finding(
                            name,
                            _line_of(code, p.offset),
                            "struct-arg",
                            f"{where} passes '{' '.join(words)}' by value; pass scalars (int/uint/float) or a buffer",
                        )
                    )
        if f.is_kernel and "reqd_work_group_size" not in f.header:
            found.append(
                Finding(
                    name,
                    _line_of(code, f.name_offset),
                    "work-group-size",
                    f"kernel {f.name} has no __attribute__((reqd_work_group_size(...)))",
                )
            )

    # recursion: cycles in the call graph of this file's functions
    def cycle_from(start):
        stack, seen = [(start, [start])], set()
        while stack:
            node, path = stack.pop()
            for g in calls.get(node, ()):
                if g == start:
                    return path + [g]
                if g not in seen:
                    seen.add(g)
                    stack.append((g, path + [g]))
        return None

    for f in funcs:
        cyc = cycle_from(f.name)
        if cyc:
            how = "calls itself" if len(cyc) == 2 else "is recursive via " + " -> ".join(cyc)
            found.append(Finding(name, _line_of(code, f.name_offset), "recursion", f"function {f.name} {how}"))
    return found


def _loop_findings(code: str, name: str) -> list:
    found = []
    for m in _WHILE.finditer(code):
        if m.group(1) == "while":
            # the `while` of a do-while is reported with its `do`
            before = code[: m.start()].rstrip()
            if before.endswith("}"):
                open_at = _match_open(code, len(before) - 1, "{", "}")
                if open_at >= 0 and re.search(r"\bdo\s*$", code[:open_at]):
                    continue
        found.append(
            Finding(
                name,
                _line_of(code, m.start()),
                "unbounded-loop",
                f"'{m.group(1)}' loop; use a for loop bounded by a macro, constant or variable",
            )
        )
    for m in _FOR.finditer(code):
        open_at = m.end() - 1
        close = _match_close(code, open_at, "(", ")")
        if close < 0:
            continue
        parts = _split_top(code[open_at + 1 : close], ";")
        if len(parts) != 3:
            continue
        cond = parts[1].strip()
        if not cond:
            found.append(
                Finding(
                    name,
                    _line_of(code, m.start()),
                    "unbounded-loop",
                    "for loop without a condition (for(;;)); bound it by a macro or variable",
                )
            )
        elif not re.search(r"<|>|!=", cond):
            found.append(
                Finding(
                    name,
                    _line_of(code, m.start()),
                    "unbounded-loop",
                    f"for loop condition '{cond}' is not a comparison against a bound",
                )
            )
    return found


def _split_top(text: str, sep: str) -> list:
    parts, depth, start = [], 0, 0
    for j, ch in enumerate(text):
        if ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch == sep and depth == 0:
            parts.append(text[start:j])
            start = j + 1
    parts.append(text[start:])
    return parts


def lint_source(text: str, name: str = "<source>") -> list:
    """Findings for OpenCL C source `text` (reported as file `name`), sorted by line."""
    code = strip_comments(text)
    directive = _directive_lines(code)
    debug = _debug_lines(code)
    found = []

    simple = [
        (_IMAGE, "image-type", "image/sampler '{0}' is not portable; use buffers (portable subset rule 2)"),
        (_DOUBLE, "double", "'{0}': float only, no double (portable subset rule 1)"),
        (_VEC3, "vec3", "3-element vector '{0}'; use float4/int4 with w ignored (portable subset rule 1)"),
        (_FMA, "fma", "'{0}()' is emulated in software on PoCL 3.0 (~10x slower); write a * b + c"),
        (_GOTO, "goto", "'goto' is not allowed (portable subset rule 5)"),
        (_FUNC_PTR, "function-pointer", "function pointers are not allowed (portable subset rule 5)"),
    ]
    for pattern, rule, message in simple:
        for m in pattern.finditer(code):
            found.append(Finding(name, _line_of(code, m.start()), rule, message.format(" ".join(m.group(1).split()))))
    for m in _PRINTF.finditer(code):
        line = _line_of(code, m.start())
        if not debug[line - 1]:
            found.append(
                Finding(name, line, "printf", f"printf outside '#ifdef {_DEBUG_MACRO}' (portable subset rule 9)")
            )
    found += _literal_findings(code, name, directive)
    if Path(name).name != TARGET_HEADER:
        for m in _BUILTIN.finditer(code):
            found.append(
                Finding(
                    name,
                    _line_of(code, m.start()),
                    "builtin",
                    f"'{m.group(1)}' outside common/{TARGET_HEADER}: target-only instructions go "
                    "there, behind the macros the host sets",
                )
            )

    structural = _blank_directives(code)
    found += _loop_findings(structural, name)
    found += _function_findings(structural, name)
    return sorted(set(found), key=lambda f: (f.line, f.rule, f.message))


def lint_file(path) -> list:
    path = Path(path)
    return lint_source(path.read_text(), str(path))


def kernel_files() -> list:
    """Every kernel source of the package: kernels/*.cl and kernels/common/*.h."""
    root = Path(__file__).resolve().parents[1] / "kernels"
    return sorted(root.glob("*.cl")) + sorted((root / "common").glob("*.h"))


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    if any(a in ("-h", "--help") for a in args):
        print(__doc__.strip())
        return 0
    paths = [Path(a) for a in args] or kernel_files()
    findings = []
    for path in paths:
        try:
            findings += lint_file(path)
        except OSError as exc:
            print(f"{path}: error: {exc}", file=sys.stderr)
            return 2
    for f in findings:
        print(f)
    if findings:
        print(f"{len(findings)} finding(s) in {len(paths)} file(s)", file=sys.stderr)
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
