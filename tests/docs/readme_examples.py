#!/usr/bin/env python3
"""The READMEs' code blocks, run and checked (tests/docs, labels integration;doc).

  readme_examples.py run README --source DIR --build DIR [--assets-ref DIR] [--timeout S]
      Runs README's ```sh and ```console blocks, in order, in one bash session (as a user who
      follows the README command by command in one terminal), in a fresh temporary folder laid out
      like a clone: every top-level entry of the source tree is a symbolic link there, build/ is the
      build tree (its bin/ on PATH) and ../shared/assets-ref is FACECAST_ASSETS_REF. Placeholders
      become values that work here: HOST (and UNREAL_HOST, UNREAL, 10.0.0.5) 127.0.0.1; each port
      number after an address (or --port) a free port, the same one everywhere in the README; /tmp/
      and $HOME the temporary folder. A block fails on its first failing command (set -e, pipefail;
      `a && b` chains count as separate commands) or when a console block's output lines are not
      in what the commands printed (in order; `...` matches anything); the failure names README:LINE
      and shows the output. Exit 0 when every block ran or was skipped with a reason, 77 (ctest
      SKIP_RETURN_CODE) when all were skipped, 1 otherwise. Nothing in the source tree may change.

  readme_examples.py lint --source DIR [--expect README ...]
      Every fence in every Markdown file has a language from KNOWN_LANGUAGES, there is no indented
      (unlabelled) code block, every doc-test marker is well-formed, python blocks compile and json
      blocks parse, README.md's Quick start test line is what .ci/run runs, and the READMEs with
      sh/console blocks are exactly those ctest runs (--expect, from tests/docs/CMakeLists.txt).
      Prints the counts: blocks run by default, slow, skipped (each with its reason), cpp snippets.

  readme_examples.py cpp --source DIR --out DIR
      Writes each ```cpp block of every README as OUT/readme_<folder>_cpp<N>.cc (with its
      prelude/epilogue markers) and OUT/snippets.cmake listing them for CMake to compile and link
      (and every Markdown file as a configure dependency).

Markers are HTML comments (invisible on GitHub) on the lines right before a fence (several may
stack) or, for `check`, right after its closing fence:
  <!-- doc-test: skip: REASON -->      not run here; the reason is printed (a live camera, sudo, ...)
  <!-- doc-test: slow: REASON -->      over a test's minute: runs only in the README's `slow` test
  <!-- doc-test: run-for SECONDS -->   each command of the block that is still running after SECONDS
                                       (a server or bridge in the foreground) is stopped with SIGINT
                                       and counts as a success if it had not failed by then
  <!-- doc-test: setup               hidden commands run before the block (the inputs a user would
  COMMANDS -->                         already have: a recording, a token)
  <!-- doc-test: check               hidden commands run after the block: what it should have made
  COMMANDS -->
  <!-- doc-test: prelude / epilogue   (cpp) code put before / after the snippet, for a fragment
  CODE -->
  <!-- doc-test: link TARGET ... -->   (cpp) the libraries it links (default facecast::client)
"""

import argparse
import json
import os
import re
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

# Fence languages a README may use. sh and console run; cpp compiles; the rest are shown only.
KNOWN_LANGUAGES = {"sh", "console", "text", "cpp", "c", "cmake", "python", "csharp", "json",
                   "ini", "yaml", "csv"}
RUN_LANGUAGES = {"sh", "console"}
MARKER = re.compile(r"^<!-- doc-test: (.*?)(-->)?$")
DIRECTIVES = ("skip", "slow", "run-for", "setup", "check", "prelude", "epilogue", "link")
SKIP_RC = 77
MARK = "@@doc-test-mark-" + os.urandom(6).hex()  # The script's marks in the output stream.


class Block:
    def __init__(self, path, line, language):
        self.path = path          # README path relative to the source tree
        self.line = line          # 1-based line of the opening fence
        self.end = None           # and of the closing one
        self.language = language
        self.lines = []           # the block's text, one entry per line
        self.skip = None          # reason
        self.slow = None          # reason: runs only in the README's _slow test
        self.run_for = None       # seconds
        self.setup = []           # (readme line, text)
        self.check = []
        self.prelude = []
        self.epilogue = []
        self.link = []

    def where(self):
        return f"{self.path}:{self.line}"


class Error(Exception):
    pass


def parse_markers(lines, i, path):
    """The marker starting at lines[i]: (directive, argument, body lines, next index)."""
    m = MARKER.match(lines[i].strip())
    text = m.group(1).strip()
    body = []
    j = i + 1
    if not m.group(2):  # Multi-line: up to a line that is `-->`.
        while j < len(lines) and lines[j].strip() != "-->":
            body.append((j + 1, lines[j]))
            j += 1
        if j == len(lines):
            raise Error(f"{path}:{i + 1}: doc-test marker without a closing '-->'")
        j += 1
    word = re.match(r"[a-z-]+", text)
    directive = word.group(0) if word else ""
    if directive not in DIRECTIVES:
        raise Error(f"{path}:{i + 1}: unknown doc-test marker '{text}' "
                    f"(expected one of: {', '.join(DIRECTIVES)})")
    argument = text[len(directive):].strip()
    if directive in ("skip", "slow"):
        if not argument.startswith(":") or not argument[1:].strip():
            raise Error(f"{path}:{i + 1}: 'doc-test: {directive}' needs a reason: "
                        f"<!-- doc-test: {directive}: needs a live camera -->")
        argument = argument[1:].strip()
    if directive in ("setup", "check", "prelude", "epilogue", "link") and argument.startswith(":"):
        argument = argument[1:].strip()
    if directive == "run-for" and not re.fullmatch(r"\d+(\.\d+)?", argument):
        raise Error(f"{path}:{i + 1}: 'doc-test: run-for' needs seconds, got '{argument}'")
    if directive in ("setup", "check", "prelude", "epilogue") and argument:
        body.insert(0, (i + 1, argument))
    if directive in ("setup", "check", "prelude", "epilogue") and not body:
        raise Error(f"{path}:{i + 1}: 'doc-test: {directive}' without commands")
    if directive == "link" and not argument:
        raise Error(f"{path}:{i + 1}: 'doc-test: link' names no library")
    return directive, argument, body, j


def apply_marker(block, directive, argument, body):
    if directive == "skip":
        block.skip = argument
    elif directive == "slow":
        block.slow = argument
    elif directive == "run-for":
        block.run_for = float(argument)
    elif directive == "link":
        block.link += argument.split()
    else:
        getattr(block, directive).extend(body)


def parse(path, text):
    """Every fenced block of a Markdown file, with its markers; raises Error on a malformed one."""
    lines = text.split("\n")
    blocks = []
    pending = []  # markers seen right before the next fence
    indented = []  # lines that open an indented code block
    i = 0
    previous_blank = True
    in_list = False
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if MARKER.match(stripped):
            start = i + 1
            directive, argument, body, i = parse_markers(lines, i, path)
            if directive == "check":
                if not blocks or blocks[-1].end + 1 != start:
                    raise Error(f"{path}:{start}: 'doc-test: check' must come right after a "
                                "block's closing fence")
                apply_marker(blocks[-1], directive, argument, body)
            else:
                pending.append((directive, argument, body))
            continue
        fence = re.match(r"^( {0,3})(```+|~~~+)(.*)$", line)
        if fence:
            indent, ticks, info = fence.groups()
            block = Block(path, i + 1, info.strip())
            for marker in pending:
                apply_marker(block, *marker)
            pending = []
            i += 1
            while i < len(lines) and not lines[i].strip().startswith(ticks):
                body_line = lines[i]
                block.lines.append(body_line[len(indent):] if body_line.startswith(indent)
                                   else body_line.lstrip())
                i += 1
            if i == len(lines):
                raise Error(f"{path}:{block.line}: fence never closed")
            block.end = i + 1
            blocks.append(block)
            i += 1
            previous_blank = False
            continue
        if pending:
            raise Error(f"{path}:{i + 1}: a doc-test marker must be right before a fence")
        if stripped:
            # An indented code block: four spaces after a blank line, outside a list item (whose
            # continuation paragraphs are indented too).
            item = re.match(r"^ {0,3}([-*+]|\d+[.)])\s", line)
            if item:
                in_list = True
            elif not line.startswith(" ") and (previous_blank or line.startswith("#")):
                in_list = False
            if previous_blank and line.startswith("    ") and not in_list and not item:
                indented.append(i + 1)
        previous_blank = not stripped
        i += 1
    if pending:
        raise Error(f"{path}: a doc-test marker at the end, with no fence after it")
    return blocks, indented


# --- lint -------------------------------------------------------------------------------------

def markdown_files(source):
    for root, dirs, files in os.walk(source):
        rel = os.path.relpath(root, source)
        dirs[:] = sorted(d for d in dirs
                         if not d.startswith(".") and not (rel == "." and d.startswith("build")))
        for name in sorted(files):
            if name.endswith(".md"):
                yield os.path.normpath(os.path.join(rel, name))


def lint(args):
    problems = []
    runnable = set()
    counts = {}
    all_blocks = []
    for path in markdown_files(args.source):
        with open(os.path.join(args.source, path), encoding="utf-8") as f:
            text = f.read()
        try:
            blocks, indented = parse(path, text)
        except Error as e:
            problems.append(str(e))
            continue
        for line in indented:
            problems.append(f"{path}:{line}: an indented code block: make it a fence with a "
                            f"language ({', '.join(sorted(KNOWN_LANGUAGES))})")
        all_blocks += blocks
        for b in blocks:
            counts[b.language] = counts.get(b.language, 0) + 1
            problems += content_problems(b)
            if not b.language:
                problems.append(f"{b.where()}: a fence without a language: say what it is "
                                "(sh: commands to type; console: `$ ` commands and their output; "
                                "text: output, synopses, layouts; cpp, c, json, ...)")
            elif b.language.split()[0] not in KNOWN_LANGUAGES:
                problems.append(f"{b.where()}: unknown fence language '{b.language}' "
                                f"(known: {', '.join(sorted(KNOWN_LANGUAGES))})")
            if b.language in RUN_LANGUAGES:
                runnable.add(path)
            elif b.skip or b.run_for or b.setup or b.check:
                problems.append(f"{b.where()}: run markers on a '{b.language}' block, which is "
                                "not run (only sh and console are)")
            if b.language == "console" and not any(l.startswith("$ ") for l in b.lines):
                problems.append(f"{b.where()}: a console block without a `$ ` command")
            if (b.prelude or b.epilogue or b.link) and b.language != "cpp":
                problems.append(f"{b.where()}: cpp markers on a '{b.language}' block")
    problems += quick_start_is_ci(args.source)
    summary = []
    runs = [b for b in all_blocks if b.language in RUN_LANGUAGES]
    default = [b for b in runs if not b.skip and not b.slow]
    slow = [b for b in runs if b.slow and not b.skip]
    skipped = [b for b in runs if b.skip]
    summary.append(f"sh/console blocks: {len(runs)}: {len(default)} run in the default doc_ tests, "
                   f"{len(slow)} only in the slow ones, {len(skipped)} skipped")
    summary += [f"  slow     {b.where()}: {b.slow}" for b in slow]
    summary += [f"  skipped  {b.where()}: {b.skip}" for b in skipped]
    cpps = [b for b in all_blocks if b.language == "cpp"]
    summary.append(f"cpp snippets compiled and linked: {len(cpps)} "
                   f"({', '.join(b.where() for b in cpps) or 'none'})")
    if args.expect is not None:
        expected = set(args.expect)
        for path in sorted(runnable - expected):
            problems.append(f"{path}: has sh/console blocks but no doc test (re-run cmake: "
                            "tests/docs/CMakeLists.txt adds one per such README)")
        for path in sorted(expected - runnable):
            problems.append(f"{path}: has a doc test but no sh/console block")
    print("fences by language: " + ", ".join(f"{k or '(none)'} {v}"
                                             for k, v in sorted(counts.items())))
    print("\n".join(summary))
    for p in problems:
        print(p)
    if problems:
        print(f"{len(problems)} problem(s)")
        return 1
    print(f"every fence is labelled; {len(runnable)} READMEs have blocks that run")
    return 0


def content_problems(block):
    """A block that says it is Python or JSON must be that (compiled, parsed; not run)."""
    text = "\n".join(block.lines) + "\n"
    if block.language == "python":
        try:
            compile(text, block.where(), "exec")
        except SyntaxError as e:
            return [f"{block.path}:{block.line + (e.lineno or 1)}: not Python: {e.msg}"]
    if block.language == "json":
        try:
            json.loads(text)
        except ValueError as e:
            return [f"{block.path}:{block.line + getattr(e, 'lineno', 1)}: not JSON: {e}"]
    return []


def quick_start_is_ci(source):
    """README.md's Quick start test command is skipped by its doc test because CI runs it: .ci/run
    must go on calling exactly that line."""
    with open(os.path.join(source, "README.md"), encoding="utf-8") as f:
        blocks, _ = parse("README.md", f.read())
    quick = [b for b in blocks if b.language == "sh" and
             any("quickstart.sh test" in line for line in b.lines)]
    if not quick:
        return ["README.md: no sh block with the Quick start's `deploy/quickstart.sh test`"]
    command = next(line for line in quick[0].lines if "quickstart.sh test" in line).strip()
    try:
        with open(os.path.join(source, ".ci", "run"), encoding="utf-8") as f:
            ci = [line.strip() for line in f]
    except OSError as e:
        return [f".ci/run: cannot read it ({e}); README.md's Quick start says CI runs "
                f"`{command}`"]
    if command not in ci:
        return [f"{quick[0].where()}: the Quick start's `{command}` is not a line of .ci/run "
                "(README.md says CI runs it; its doc test skips it for that reason)"]
    return []


def runnable_readmes(args):
    for path in markdown_files(args.source):
        with open(os.path.join(args.source, path), encoding="utf-8") as f:
            try:
                blocks, _ = parse(path, f.read())
            except Error:
                blocks = []
        if any(b.language in RUN_LANGUAGES for b in blocks):
            slow = any(b.slow and b.language in RUN_LANGUAGES for b in blocks)
            print(path + (" slow" if slow else ""))
    return 0


# --- cpp ----------------------------------------------------------------------------------------

def cpp(args):
    os.makedirs(args.out, exist_ok=True)
    entries = []
    for path in markdown_files(args.source):
        with open(os.path.join(args.source, path), encoding="utf-8") as f:
            blocks, _ = parse(path, f.read())
        ordinal = 0
        for b in blocks:
            if b.language != "cpp":
                continue
            ordinal += 1  # Names by position, not line: editing the README keeps the target.
            stem = re.sub(r"[^a-z0-9]+", "_", os.path.dirname(path).lower()).strip("_") or "top"
            name = f"readme_{stem}_cpp{ordinal}"
            code = [f"// Generated from {path}:{b.line} by tests/docs/readme_examples.py: "
                    "edit the README, not this."]
            code += [t for _, t in b.prelude]
            code.append(f"#line {b.line + 1} \"{path}\"")
            code += b.lines
            code += [t for _, t in b.epilogue]
            text = "\n".join(code) + "\n"
            out = os.path.join(args.out, name + ".cc")
            old = open(out).read() if os.path.exists(out) else None
            if old != text:  # Unchanged files keep their time stamp: no rebuild.
                with open(out, "w") as f:
                    f.write(text)
            entries.append((name, path, b.line, b.link or ["facecast::client"]))
    with open(os.path.join(args.out, "snippets.cmake"), "w") as f:
        # CMake configures again when any Markdown file changes (a new block, a new README).
        for path in markdown_files(args.source):
            f.write("set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "
                    f'"{os.path.join(os.path.realpath(args.source), path)}")\n')
        for name, path, line, libs in entries:
            f.write(f'list(APPEND readme_snippets "{name}")\n'
                    f'set(readme_snippet_{name}_where "{path}:{line}")\n'
                    f'set(readme_snippet_{name}_libs {" ".join(libs)})\n')
    return 0


# --- run ----------------------------------------------------------------------------------------

def free_port(taken):
    """A port free for both UDP and TCP on 127.0.0.1, not already handed out."""
    while True:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as t:
            t.bind(("127.0.0.1", 0))
            port = t.getsockname()[1]
            try:
                with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as u:
                    u.bind(("127.0.0.1", port))
            except OSError:
                continue
        if port not in taken:
            taken.add(port)
            return port


ADDRESS = re.compile(r"(?<![\w.])(HOST|UNREAL_HOST|UNREAL|localhost|127\.0\.0\.1|0\.0\.0\.0|"
                     r"10\.0\.0\.5)(:)(\d{2,5})\b|(--port )(\d{2,5})\b")


class Substitution:
    """The placeholders and ports of one README, the same value everywhere in it."""

    def __init__(self, work):
        self.work = work
        self.ports = {}
        self.taken = set()

    def port(self, number):
        if number not in self.ports:
            self.ports[number] = free_port(self.taken)
        return str(self.ports[number])

    def __call__(self, text):
        def address(m):
            if m.group(4):
                return m.group(4) + self.port(m.group(5))
            host = m.group(1)
            host = "0.0.0.0" if host == "0.0.0.0" else "127.0.0.1"
            return host + ":" + self.port(m.group(3))
        text = ADDRESS.sub(address, text)
        text = re.sub(r"(?<![\w.])(UNREAL_HOST|HOST|10\.0\.0\.5)(?![\w.])", "127.0.0.1", text)
        text = re.sub(r"(?<![\w.])/tmp/", self.work + "/tmp/", text)
        return text


def shell_words_split_and(line):
    """`a && b && c` at the top level of a line -> [a, b, c] (quotes and $( ) respected), so that
    set -e stops at the failing one, as the chain would; other lines come back whole."""
    parts, current, depth, quote, i = [], "", 0, None, 0
    while i < len(line):
        c = line[i]
        if quote:
            if c == "\\" and quote == '"':
                current += line[i:i + 2]
                i += 2
                continue
            if c == quote:
                quote = None
        elif c in "'\"":
            quote = c
        elif c == "#" and (not current or current[-1].isspace()):
            current += line[i:]
            break
        elif c == "(":
            depth += 1
        elif c == ")":
            depth -= 1
        elif line.startswith("&&", i) and depth == 0:
            parts.append(current.rstrip())
            current = ""
            i += 2
            continue
        current += c
        i += 1
    parts.append(current)
    return [p.strip() for p in parts]


def without_comment(line):
    """The line without a trailing `# comment` (outside quotes)."""
    quote = None
    for i, c in enumerate(line):
        if quote:
            if c == quote:
                quote = None
        elif c in "'\"":
            quote = c
        elif c == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i]
    return line


COMPOUND_OPEN = re.compile(r"(^|[;&|\s])(for|while|until|if|case)\s")
COMPOUND_CLOSE = re.compile(r"(^|[;\s])(done|fi|esac)\b")


def commands_of(block, substitute):
    """The block as (readme line, command text) logical lines: continuation lines joined; for a
    console block, only the `$ ` lines."""
    out = []
    pending, start = "", None
    for k, raw in enumerate(block.lines):
        number = block.line + 1 + k
        line = raw
        if block.language == "console":
            if not line.startswith("$ ") and not pending:
                continue
            if line.startswith("$ "):
                line = line[2:]
        if start is None:
            start = number
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        pending += line
        if pending.strip():
            out.append((start, substitute(pending)))
        pending, start = "", None
    return out


def expected_output(block):
    """A console block's output lines (everything that is not a `$ ` command or its continuation)."""
    expected, continued = [], False
    for k, line in enumerate(block.lines):
        if line.startswith("$ ") or continued:
            continued = line.endswith("\\")
            continue
        if line.strip():
            expected.append((block.line + 1 + k, line.rstrip()))
    return expected


def matches(expected, actual):
    pattern = ".*".join(re.escape(p) for p in expected.strip().split("..."))
    return re.search(pattern, actual) is not None


def script_for(blocks, substitute):
    """The bash script for the README's runnable blocks and a map from its lines to README lines."""
    lines, where = [], {}

    def emit(text, readme_line):
        lines.append(text)
        where[len(lines)] = readme_line

    emit("set -e -o pipefail", None)
    # A failing command: say where, exit with its status (bash's ERR trap sees $LINENO).
    emit(f"trap '__fc_rc=$?; printf \"\\n{MARK} fail %s %s\\n\" $LINENO $__fc_rc; exit $__fc_rc' ERR",
         None)
    # For setup markers: a virtual X display (Xvfb) for the viewer, as xvfb-run would give it.
    emit("start_virtual_display() { exec 5< <(Xvfb -displayfd 1 -nolisten tcp 2>/dev/null); "
         "local d; read -r -t 10 -u 5 d; export DISPLAY=:$d; }", None)
    # Waits (at most 10 s) until each port is bound on this machine (UDP or TCP, as /proc shows).
    emit("__fc_wait_ports() { local p i; for p in \"$@\"; do for i in $(seq 100); do"
         " grep -qi \"^ *[0-9]*: [0-9A-F]*:$(printf %04X \"$p\") \" /proc/net/tcp /proc/net/udp"
         " /proc/net/tcp6 /proc/net/udp6 2>/dev/null && break; sleep 0.1; done; done; }", None)
    emit("__fc_run_for() { local s=$1; shift; local rc=0; timeout -s INT -k 5 \"$s\" \"$@\" || rc=$?;"
         " if [ $rc -eq 124 ]; then echo \"(still running after ${s} s: stopped, as intended)\";"
         " return 0; fi; return $rc; }", None)
    def emit_commands(commands, run_for):
        depth = 0
        for number, text in commands:
            opening = len(COMPOUND_OPEN.findall(text))
            closing = len(COMPOUND_CLOSE.findall(text))
            simple = depth == 0 and opening == 0 and closing == 0
            depth += opening - closing
            for piece in shell_words_split_and(text) if simple else [text]:
                code = without_comment(piece).rstrip()
                background = simple and code.endswith("&") and not code.endswith("&&")
                if run_for and simple and not background and \
                        not re.match(r"^\s*(#|$|\w+=\S*\s*(;|$))", piece):
                    piece = f"__fc_run_for {run_for:g} {piece}"
                emit(piece, number)
                if background:
                    # A server started in the background: the next line, typed by a person, comes
                    # once it listens (its ports are bound) and a moment later.
                    ports = re.findall(r"--(?:listen|metrics|port)[ =](?:[\w.]+:)?(\d+)", code)
                    emit(f"__fc_wait_ports {' '.join(ports)}; sleep 0.3", number)

    for index, b in enumerate(blocks):
        if b.skip:
            continue
        emit(f"printf '\\n{MARK} block {index}\\n'", None)
        emit_commands([(n, substitute(t)) for n, t in b.setup], None)
        emit_commands(commands_of(b, substitute), b.run_for)
        emit_commands([(n, substitute(t)) for n, t in b.check], None)
        emit(f"printf '\\n{MARK} done {index}\\n'", None)
    return "\n".join(lines) + "\n", where


def source_snapshot(source):
    """Every file of the source tree but the build trees (and Python's caches, which a parallel
    test importing from the tree may write) with its time and size."""
    state = {}
    for root, dirs, files in os.walk(source):
        rel = os.path.relpath(root, source)
        dirs[:] = [d for d in dirs if not d.startswith(".") and d != "__pycache__" and
                   not (rel == "." and d.startswith("build"))]
        for name in files:
            p = os.path.join(root, name)
            try:
                st = os.lstat(p)
            except OSError:
                continue
            state[os.path.relpath(p, source)] = (st.st_mtime_ns, st.st_size)
    return state


def lay_out_clone(work, source, build, assets_ref):
    clone = os.path.join(work, "clone")
    os.makedirs(clone)
    for name in os.listdir(source):
        if name == ".git" or name.startswith("build"):
            continue
        os.symlink(os.path.join(source, name), os.path.join(clone, name))
    os.symlink(build, os.path.join(clone, "build"))
    if assets_ref and os.path.isdir(assets_ref):
        os.makedirs(os.path.join(work, "shared"))
        os.symlink(assets_ref, os.path.join(work, "shared", "assets-ref"))
    for d in ("tmp", "home"):
        os.makedirs(os.path.join(work, d))
    return clone


def run(args):
    source = os.path.realpath(args.source)
    build = os.path.realpath(args.build)
    bin_dir = os.path.join(build, "bin")
    path = args.readme
    with open(os.path.join(source, path), encoding="utf-8") as f:
        blocks, _ = parse(path, f.read())
    blocks = [b for b in blocks if b.language in RUN_LANGUAGES]
    if not blocks:
        print(f"{path}: no sh/console block")
        return 1
    assets_ok = bool(args.assets_ref) and os.path.isdir(args.assets_ref)
    for b in blocks:
        if b.slow and not b.skip and not args.slow:
            b.skip = f"slow ({b.slow}): runs in the `slow` test of this README"
    for b in blocks:
        text = "\n".join(b.lines + [t for _, t in b.setup + b.check])
        if not b.skip and "assets-ref" in text and not assets_ok:
            b.skip = f"needs ../shared/assets-ref ({args.assets_ref or 'not configured'}: absent)"
    work = tempfile.mkdtemp(prefix="facecast_doc_")
    try:
        clone = lay_out_clone(work, source, build, args.assets_ref)
        substitute = Substitution(work)
        script, where = script_for(blocks, substitute)
        with open(os.path.join(work, "readme.sh"), "w") as f:
            f.write(script)
        env = dict(os.environ)
        env.update(PATH=bin_dir + os.pathsep + env.get("PATH", "/usr/bin:/bin"),
                   HOME=os.path.join(work, "home"), TMPDIR=os.path.join(work, "tmp"),
                   FACECAST_DOC_TEST="1")
        before = source_snapshot(source)
        started = time.monotonic()
        proc = subprocess.Popen(["bash", os.path.join(work, "readme.sh")], cwd=clone, env=env,
                                stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, start_new_session=True)
        # One stream for the commands' output and the script's marks, so their order is the
        # order things happened in.
        output = bytearray()
        marks = []  # (offset where the mark starts, offset after it, event, arrival time)
        mark = re.compile(rb"\n" + re.escape(MARK.encode()) + rb" ([^\n]*)\n")
        scanned = 0
        timed_out = False
        os.set_blocking(proc.stdout.fileno(), False)
        shell_done_at = None
        while True:
            remaining = args.timeout - (time.monotonic() - started)
            if remaining <= 0:
                timed_out = True
                break
            ready, _, _ = select.select([proc.stdout], [], [], min(remaining, 0.2))
            data = os.read(proc.stdout.fileno(), 65536) if ready else b""
            if ready and not data:
                break  # Everyone closed the pipe.
            output += data
            now = time.monotonic()
            for m in mark.finditer(bytes(output), max(0, scanned - 1)):
                marks.append((m.start(), m.end(), m.group(1).decode(), now))
                scanned = m.end()
            if proc.poll() is not None:
                # The shell is done; what it left in the background may hold the pipe open.
                shell_done_at = shell_done_at or now
                if now - shell_done_at > 0.3:
                    break
        # The shell and everything it started in the background (servers, Redis).
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                proc.wait(timeout=3)
                time.sleep(0.2)
            except subprocess.TimeoutExpired:
                continue
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        rc = proc.wait()
        after = source_snapshot(source)
        return report(path, blocks, marks, bytes(output), rc, timed_out, where, before, after,
                      args, started)
    finally:
        if args.keep:
            print(f"kept {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)


def report(path, blocks, marks, raw, rc, timed_out, where, before, after, args, started):
    ok = True
    done = 0
    segments = {}  # block index -> (output text, seconds)
    current, offset, since = None, 0, started
    failure = None

    def between(a, b):
        return raw[a:b].decode(errors="replace") + ("\n" if b is not None else "")

    for position, after_mark, event, t in marks:
        kind, _, rest = event.partition(" ")
        if kind == "block":
            current, offset, since = int(rest), after_mark, t
        elif kind == "done":
            segments[current] = (between(offset, position), t - since)
            current = None
        elif kind == "fail":
            line, _, status = rest.partition(" ")
            failure = (current, int(line), int(status), between(offset, position))
    text = raw.decode(errors="replace")
    if current is not None and failure is None:
        failure = (current, None, rc, between(offset, None))
    for index, b in enumerate(blocks):
        if b.skip:
            print(f"{b.where()} {b.language}: SKIPPED: {b.skip}")
            continue
        if index in segments:
            out, seconds = segments[index]
            missing = []
            if b.language == "console":
                position = 0
                lines = out.split("\n")
                for number, want in expected_output(b):
                    while position < len(lines) and not matches(want, lines[position]):
                        position += 1
                    if position == len(lines):
                        missing.append((number, want))
                        break
                    position += 1
            if missing:
                ok = False
                number, want = missing[0]
                print(f"{path}:{number}: FAILED: the README shows this output, the commands did "
                      f"not print it (in this order):\n  {want}\n--- what they printed:\n{out}---")
            else:
                done += 1
                print(f"{b.where()} {b.language}: ran ({seconds:.1f} s)")
                if args.verbose:
                    print(out + "---")
            continue
        ok = False
        if failure and failure[0] == index:
            _, script_line, status, out = failure
            line = where.get(script_line) if script_line else None
            at = f"{path}:{line}" if line else b.where()
            why = f"timed out after {args.timeout:g} s" if timed_out else f"exit status {status}"
            print(f"{at}: FAILED: {why}; the output:\n{out}---")
        elif timed_out:
            print(f"{b.where()}: FAILED: not reached in {args.timeout:g} s")
        else:
            print(f"{b.where()}: FAILED: not reached (the session ended with status {rc}):\n"
                  f"{text[-4000:]}")
        break
    changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
    if changed:
        ok = False
        print(f"{path}: FAILED: the examples changed the source tree (a README must not write "
              f"into a clone's files): {', '.join(changed[:10])}")
    skipped = [b for b in blocks if b.skip]
    print(f"{path}: {len(blocks)} blocks: {done} ran, {len(skipped)} skipped"
          f"{'' if ok else ', FAILED'}")
    if not ok:
        return 1
    return SKIP_RC if done == 0 else 0


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run one README's sh/console blocks")
    r.add_argument("readme", help="README path relative to --source")
    r.add_argument("--source", required=True)
    r.add_argument("--build", required=True)
    r.add_argument("--assets-ref", default="")
    r.add_argument("--timeout", type=float, default=50)
    r.add_argument("--slow", action="store_true", help="also the blocks marked slow")
    r.add_argument("--verbose", action="store_true", help="show every block's output")
    r.add_argument("--keep", action="store_true", help="keep the temporary folder")
    l = sub.add_parser("lint", help="every fence labelled, every marker well-formed")
    l.add_argument("--source", required=True)
    l.add_argument("--expect", nargs="*")
    c = sub.add_parser("cpp", help="write the ```cpp blocks as .cc files for CMake")
    c.add_argument("--source", required=True)
    c.add_argument("--out", required=True)
    s = sub.add_parser("list", help="the READMEs with sh/console blocks")
    s.add_argument("--source", required=True)
    args = parser.parse_args()
    try:
        return {"run": run, "lint": lint, "cpp": cpp, "list": runnable_readmes}[args.command](args)
    except Error as e:
        print(e)
        return 1


if __name__ == "__main__":
    sys.exit(main())
