#!/usr/bin/env python3
"""readme_examples.py against READMEs made to fail: each way a README example can be wrong must
fail its doc test, naming README:LINE, and what is right must pass (tests/docs, unit;doc).
  readme_examples_test.py BUILD_DIR
"""

import os
import subprocess
import sys
import tempfile
import textwrap
import unittest

RUNNER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "readme_examples.py")
BUILD = os.path.abspath(sys.argv.pop(1)) if len(sys.argv) > 1 else "build"

FENCE = "`" * 3


class Fixture:
    """A source tree with one README (and an empty .ci/run) in a temporary folder."""

    def __init__(self, readme):  # readme: its text, already dedented
        self.dir = tempfile.TemporaryDirectory(prefix="facecast_doctest_")
        self.source = self.dir.name
        os.makedirs(os.path.join(self.source, ".ci"))
        with open(os.path.join(self.source, ".ci", "run"), "w") as f:
            f.write("deploy/quickstart.sh test\n")
        self.write("README.md", readme)

    def __del__(self):
        self.dir.cleanup()

    def write(self, path, text):
        full = os.path.join(self.source, path)
        os.makedirs(os.path.dirname(full), exist_ok=True)
        with open(full, "w") as f:
            f.write(text)

    def run(self, *extra, readme="README.md"):
        p = subprocess.run([sys.executable, RUNNER, "run", readme, "--source", self.source,
                            "--build", BUILD, "--timeout", "20", *extra],
                           capture_output=True, text=True, timeout=60)
        return p.returncode, p.stdout + p.stderr

    def lint(self, *extra):
        p = subprocess.run([sys.executable, RUNNER, "lint", "--source", self.source, *extra],
                           capture_output=True, text=True, timeout=60)
        return p.returncode, p.stdout + p.stderr


QUICK_START = """\
<!-- doc-test: skip: installs packages -->
```sh
deploy/quickstart.sh test
```
"""


class Run(unittest.TestCase):
    def test_passing_blocks_share_one_shell_and_console_output_is_checked(self):
        f = Fixture(QUICK_START + textwrap.dedent("""
        ```sh
        X=hello
        echo "$X" > note.txt
        ```
        <!-- doc-test: check: grep -q hello note.txt -->

        ```console
        $ cat note.txt
        hello
        $ echo one two three
        one ... three
        ```
        """))
        rc, out = f.run()
        self.assertEqual(rc, 0, out)
        self.assertIn("README.md:6 sh: ran", out)
        self.assertIn("README.md:12 console: ran", out)
        self.assertIn("3 blocks: 2 ran, 1 skipped", out)
        self.assertIn("SKIPPED: installs packages", out)

    def test_a_failing_command_inside_an_and_chain_fails_at_its_line(self):
        f = Fixture(textwrap.dedent("""\
        ```sh
        echo first
        true && false && echo never
        echo after
        ```
        """))
        rc, out = f.run()
        self.assertEqual(rc, 1, out)
        self.assertIn("README.md:3: FAILED: exit status 1", out)
        self.assertNotIn("never", out)
        self.assertNotIn("after\n", out)

    def test_console_output_that_differs_fails_naming_the_line(self):
        f = Fixture(textwrap.dedent("""\
        ```console
        $ echo 41
        42
        ```
        """))
        rc, out = f.run()
        self.assertEqual(rc, 1, out)
        self.assertIn("README.md:3: FAILED: the README shows this output", out)

    def test_placeholders_and_ports_are_substituted_the_same_everywhere(self):
        f = Fixture(textwrap.dedent("""\
        ```sh
        echo HOST:40000 127.0.0.1:40000 0.0.0.0:9000 /tmp/x > seen.txt
        ```
        <!-- doc-test: check
        set -- $(cat seen.txt)
        test "$1" = "$2" && test "${1%%:*}" = 127.0.0.1 && test "${1##*:}" != 40000
        test "${3%%:*}" = 0.0.0.0 && test "${3##*:}" != 9000 && test "$4" = "$TMPDIR/x"
        -->
        """))
        rc, out = f.run()
        self.assertEqual(rc, 0, out)

    def test_run_for_stops_a_foreground_server_but_not_a_failure(self):
        f = Fixture(textwrap.dedent("""\
        <!-- doc-test: run-for 1 -->
        ```sh
        sleep 30
        ```

        <!-- doc-test: run-for 1 -->
        ```sh
        sh -c 'exit 3'
        ```
        """))
        rc, out = f.run()
        self.assertEqual(rc, 1, out)
        self.assertIn("README.md:2 sh: ran", out)
        self.assertIn("README.md:8: FAILED: exit status 3", out)

    def test_writing_into_the_source_tree_fails(self):
        f = Fixture(textwrap.dedent("""\
        ```sh
        echo oops > assets/generated.txt
        ```
        """))
        f.write("assets/keep.txt", "committed\n")
        rc, out = f.run()
        self.assertEqual(rc, 1, out)
        self.assertIn("changed the source tree", out)
        self.assertIn("assets/generated.txt", out)

    def test_all_skipped_is_a_skip_and_slow_runs_only_when_asked(self):
        f = Fixture(textwrap.dedent("""\
        <!-- doc-test: slow: takes long -->
        ```sh
        echo slow-ran
        ```
        """))
        rc, out = f.run()
        self.assertEqual(rc, 77, out)
        self.assertIn("SKIPPED: slow (takes long)", out)
        rc, out = f.run("--slow", "--verbose")
        self.assertEqual(rc, 0, out)
        self.assertIn("slow-ran", out)

    def test_a_timeout_names_the_block(self):
        f = Fixture(textwrap.dedent("""\
        ```sh
        sleep 60
        ```
        """))
        p = subprocess.run([sys.executable, RUNNER, "run", "README.md", "--source", f.source,
                            "--build", BUILD, "--timeout", "2"], capture_output=True, text=True,
                           timeout=60)
        self.assertEqual(p.returncode, 1, p.stdout)
        self.assertIn("README.md:1: FAILED: timed out after 2 s", p.stdout)


class Cpp(unittest.TestCase):
    def test_a_fragment_compiles_inside_its_prelude_and_epilogue_and_errors_name_the_readme(self):
        f = Fixture(QUICK_START + textwrap.dedent("""
        <!-- doc-test: prelude
        #include <vector>
        int main() {
        -->
        <!-- doc-test: epilogue: return static_cast<int>(v.size()) - 2; } -->
        <!-- doc-test: link facecast::shared -->
        ```cpp
        std::vector<int> v = {1, 2};
        ```

        ```cpp
        int main() { return undeclared; }
        ```
        """))
        out = os.path.join(f.source, "out")
        p = subprocess.run([sys.executable, RUNNER, "cpp", "--source", f.source, "--out", out],
                           capture_output=True, text=True, timeout=60)
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        with open(os.path.join(out, "snippets.cmake")) as listing:
            cmake = listing.read()
        self.assertIn('"readme_top_cpp1"', cmake)
        self.assertIn("set(readme_snippet_readme_top_cpp1_libs facecast::shared)", cmake)
        self.assertIn("set(readme_snippet_readme_top_cpp2_libs facecast::client)", cmake)
        good = subprocess.run(["c++", "-std=c++20", "-fsyntax-only",
                               os.path.join(out, "readme_top_cpp1.cc")],
                              capture_output=True, text=True)
        self.assertEqual(good.returncode, 0, good.stderr)
        bad = subprocess.run(["c++", "-std=c++20", "-fsyntax-only",
                              os.path.join(out, "readme_top_cpp2.cc")],
                             capture_output=True, text=True)
        self.assertNotEqual(bad.returncode, 0)
        self.assertIn("README.md:17", bad.stderr)  # the README's line, not the generated file's


class Lint(unittest.TestCase):
    def test_a_labelled_tree_passes(self):
        f = Fixture(QUICK_START + "\n```text\nout\n```\n")
        rc, out = f.lint("--expect", "README.md")
        self.assertEqual(rc, 0, out)

    def test_unlabelled_fences_and_indented_blocks_fail(self):
        f = Fixture(QUICK_START + "\n```\nls\n```\n\nText:\n\n    indented code\n\n"
                    "- a list item\n\n    its second paragraph\n")
        rc, out = f.lint("--expect", "README.md")
        self.assertEqual(rc, 1, out)
        self.assertIn("README.md:6: a fence without a language", out)
        self.assertIn("README.md:12: an indented code block", out)
        self.assertNotIn("README.md:16", out)  # a list item's paragraph is not code
        self.assertIn("2 problem(s)", out)

    def test_a_skip_without_reason_and_a_stray_marker_fail(self):
        f = Fixture(QUICK_START + "\n<!-- doc-test: skip -->\n```sh\nls\n```\n")
        rc, out = f.lint("--expect", "README.md")
        self.assertEqual(rc, 1, out)
        self.assertIn("README.md:6: 'doc-test: skip' needs a reason", out)
        f = Fixture(QUICK_START + "\n<!-- doc-test: setup: ls -->\n\nprose\n")
        rc, out = f.lint("--expect", "README.md")
        self.assertEqual(rc, 1, out)
        self.assertIn("a doc-test marker must be right before a fence", out)

    def test_python_that_does_not_compile_and_json_that_does_not_parse_fail(self):
        f = Fixture(QUICK_START + "\n```python\nprint('ok')\n```\n\n```python\nif x\n```\n\n"
                    "```json\n{\"a\": [1, 2]}\n```\n\n```json\n{\"a\": 1,}\n```\n")
        rc, out = f.lint("--expect", "README.md")
        self.assertEqual(rc, 1, out)
        self.assertIn("README.md:11: not Python", out)
        self.assertIn("README.md:19: not JSON", out)
        self.assertIn("2 problem(s)", out)

    def test_a_readme_without_its_test_and_a_changed_ci_fail(self):
        f = Fixture(QUICK_START)
        f.write("server/README.md", "```sh\nls\n```\n")
        rc, out = f.lint("--expect", "README.md")
        self.assertEqual(rc, 1, out)
        self.assertIn("server/README.md: has sh/console blocks but no doc test", out)
        f = Fixture(QUICK_START)
        f.write(".ci/run", "deploy/quickstart.sh demo\n")
        rc, out = f.lint("--expect", "README.md")
        self.assertEqual(rc, 1, out)
        self.assertIn("is not a line of .ci/run", out)


if __name__ == "__main__":
    unittest.main(verbosity=2)
