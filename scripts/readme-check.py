#!/usr/bin/env python3
"""Run the README's shell commands verbatim in a fresh clone (issue 15: the first ten minutes).

Clones HEAD of this checkout beside it (so that ../shared resolves as in the README), puts
`gonio` on PATH as the README says (`cargo install --path crates/gonio`, here with --root in
the clone so nothing outside it changes), then runs every line of every ```sh block of the
README in order, in the clone, and stops at the first that fails. ```text blocks are synopses
(placeholders such as SCENE or FILE) and are not run; nor is the test-suite line (`.ci/run`
runs it) unless --with-tests. Python blocks are not run here (python/tests covers the API).

Usage: scripts/readme-check.py [--keep] [--with-tests]
"""

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def sh_lines(readme):
    """The command lines of the ```sh blocks, with the block's first line number."""
    out, block, start = [], None, 0
    for n, line in enumerate(readme.splitlines(), 1):
        fence = re.match(r"^```(\w*)", line)
        if fence and block is None:
            block, start = fence.group(1), n
        elif fence:
            block = None
        elif block == "sh":
            cmd = line.split(" #")[0].strip() if not line.lstrip().startswith("#") else ""
            if cmd:
                out.append((start, n, cmd))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--keep", action="store_true", help="keep the clone")
    ap.add_argument("--with-tests", action="store_true", help="also run the test-suite line")
    a = ap.parse_args()
    clone = tempfile.mkdtemp(prefix="readme-check-", dir=os.path.dirname(ROOT))
    try:
        subprocess.run(["git", "clone", "-q", ROOT, clone], check=True)
        prefix = os.path.join(clone, ".prefix")
        print("installing gonio (cargo install --path crates/gonio)...", flush=True)
        subprocess.run(["cargo", "install", "-q", "--path", "crates/gonio", "--root", prefix],
                       cwd=clone, check=True)
        env = dict(os.environ, PATH=os.path.join(prefix, "bin") + os.pathsep + os.environ["PATH"])
        lines = sh_lines(open(os.path.join(clone, "README.md")).read())
        failed = 0
        for block, n, cmd in lines:
            if cmd.startswith("cargo test") and not a.with_tests:
                print(f"README:{n}: skipped (the test suite: .ci/run runs it): {cmd}")
                continue
            t0 = time.time()
            r = subprocess.run(["bash", "-c", cmd], cwd=clone, env=env,
                               capture_output=True, text=True)
            ok = r.returncode == 0
            print(f"README:{n}: {'ok' if ok else 'FAILED'} ({time.time() - t0:.1f} s): {cmd}",
                  flush=True)
            if not ok:
                print(r.stderr[-2000:], file=sys.stderr)
                failed += 1
                break
        print(f"{len(lines)} README command lines, {failed} failed")
        return 1 if failed else 0
    finally:
        if not a.keep:
            shutil.rmtree(clone, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
